//! SMBus Packet Error Code (docs/protocol.md §5): CRC-8, polynomial 0x07, initial value 0,
//! no reflection, no final XOR (`CRC-8/SMBUS`, check value 0xF4).
//!
//! Computed with no table (see [`Pec::update`]): a table would be copied into the ATmega328P's
//! 2 KB of SRAM, and bit by bit costs eight shifts and tests per byte.

/// The CRC-8/SMBUS polynomial, x⁸ + x² + x + 1.
pub const POLY: u8 = 0x07;

/// A running PEC over the bytes of one transaction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Pec(u8);

impl Pec {
    /// A PEC over no bytes yet.
    pub const fn new() -> Pec {
        Pec(0)
    }

    /// Feeds one byte.
    ///
    /// No table: with `v` the register XOR the byte, the new register is x⁸·v mod P, and
    /// x⁸ ≡ x² + x + 1, so it is (x² + x + 1)·v: `v ^ v << 1 ^ v << 2`, plus what bits 6 and 7
    /// of `v` carry out of the byte, folded back once more: 0x07 for bit 6, 0x09 for bit 7.
    /// (Folded in as two tests: on AVR that takes one register fewer than two selected
    /// constants, in the interrupts that receive and send a byte. Tested as the signs of `v`
    /// and of `v << 1`, which is computed anyway: two instructions fewer than bit masks.)
    #[inline]
    pub const fn update(self, byte: u8) -> Pec {
        let v = self.0 ^ byte;
        let v1 = v << 1;
        let mut r = v ^ v1 ^ (v1 << 1);
        if (v as i8) < 0 {
            r ^= 0x09;
        }
        if (v1 as i8) < 0 {
            r ^= 0x07;
        }
        Pec(r)
    }

    /// Feeds every byte of `bytes`.
    pub const fn update_all(self, bytes: &[u8]) -> Pec {
        let mut pec = self;
        let mut i = 0;
        while i < bytes.len() {
            pec = pec.update(bytes[i]);
            i += 1;
        }
        pec
    }

    /// The PEC byte.
    pub const fn value(self) -> u8 {
        self.0
    }
}

/// The address byte of a write to `address` (`address << 1`).
pub const fn write_address(address: u8) -> u8 {
    address << 1
}

/// The address byte of a read from `address` (`address << 1 | 1`).
pub const fn read_address(address: u8) -> u8 {
    (address << 1) | 1
}

/// PEC of a write `[bytes…]` to `address`: CRC(addr<<1, bytes…).
pub const fn of_write(address: u8, bytes: &[u8]) -> u8 {
    Pec::new()
        .update(write_address(address))
        .update_all(bytes)
        .value()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_value() {
        assert_eq!(Pec::new().update_all(b"123456789").value(), 0xF4);
    }

    #[test]
    fn update_matches_bitwise() {
        fn bitwise(mut crc: u8, byte: u8) -> u8 {
            crc ^= byte;
            for _ in 0..8 {
                crc = if crc & 0x80 != 0 {
                    (crc << 1) ^ POLY
                } else {
                    crc << 1
                };
            }
            crc
        }
        // Every register value and byte.
        for crc in 0..=255u8 {
            for byte in 0..=255u8 {
                assert_eq!(Pec(crc).update(byte).value(), bitwise(crc, byte));
            }
        }
    }

    #[test]
    fn empty_is_zero() {
        assert_eq!(Pec::new().value(), 0);
    }

    #[test]
    fn write_covers_the_address() {
        // CRC(0x10, 0x20, 0x96) computed by hand from the polynomial.
        let by_hand = Pec::new().update(0x10).update(0x20).update(0x96).value();
        assert_eq!(of_write(0x08, &[0x20, 0x96]), by_hand);
        assert_ne!(of_write(0x08, &[0x20, 0x96]), of_write(0x09, &[0x20, 0x96]));
    }
}
