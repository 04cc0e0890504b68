/* Raspberry Pi Pico: RP2040 with 2 MiB of QSPI flash (W25Q16JV) and 264 KiB of SRAM. */
MEMORY {
    /* The second-stage bootloader: the boot ROM copies these 256 bytes to SRAM and runs them
       to set up execute-in-place from the flash chip. */
    BOOT2 : ORIGIN = 0x10000000, LENGTH = 0x100
    FLASH : ORIGIN = 0x10000100, LENGTH = 2048K - 0x100
    /* The four striped 64 KiB banks as one block. SRAM4 and SRAM5 (4 KiB each, at
       0x20040000) are left out: this firmware does not start core 1. */
    RAM   : ORIGIN = 0x20000000, LENGTH = 256K
}

EXTERN(BOOT2_FIRMWARE)

SECTIONS {
    /* The boot ROM expects boot2 at the very start of flash. */
    .boot2 ORIGIN(BOOT2) :
    {
        KEEP(*(.boot2));
    } > BOOT2
} INSERT BEFORE .text;
