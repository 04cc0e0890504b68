#!/usr/bin/env bash
# ATmega328P: build the firmware (protocol v1, the budget build; + stall-test; + the `ext`
# build with the extensions), build the simavr harness, run the emulation suite and the budget
# report of both builds (Markdown tables on stdout).
#
#   scripts/avr-report.sh            # everything; exit 1 if a test fails or a budget is exceeded
#   scripts/avr-report.sh report     # only build + budget report
#   scripts/avr-report.sh test       # only build + emulation suite
#
# AVR_BUDGET_GATE=0 prints the budget table but does not fail on an exceeded budget (the
# emulation suite must still pass, and a report that cannot run still fails). Default: 1.
# AVR_BUDGET_ALLOW=isr,... (read by the report) lets the v1 build exceed those budgets only
# (default: empty, every budget gated).
# The `ext` build is gated too (AVR_EXT_BUDGET_GATE, default AVR_BUDGET_GATE's) on every budget
# but those in AVR_EXT_BUDGET_ALLOW (default: flash, ram, isr, b2b-isr, the v1 build's budgets
# it does not meet; empty: all): it must fit the chip, stop within the E-stop budget, refuse no
# write of an eight-write burst, keep the stretch on spaced and on back-to-back traffic, and
# reflect a write in a read 500 µs after its STOP at every phase measured.
#
# Needs: nightly with rust-src (pinned by examples/atmega328p/rust-toolchain.toml), gcc-avr,
# avr-libc, binutils-avr (linker); for the harness: libclang-dev libelf-dev zlib1g-dev
# libzstd-dev pkg-config (simavr-ffi builds simavr from source).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
fw=$root/examples/atmega328p
harness=$root/examples/simavr-harness
what=${1:-all}
gate=${AVR_BUDGET_GATE:-1}

# the firmware crate's own toolchain file selects nightly; run cargo from inside it
unset CARGO_TARGET_DIR RUSTUP_TOOLCHAIN
(cd "$fw" && cargo build --release)
(cd "$fw" && cargo build --release --features stall-test --target-dir target/stall)
(cd "$fw" && cargo build --release --features ext --target-dir target/ext)
(cd "$fw" && cargo build --release --features ext,stall-test --target-dir target/stall-ext)
(cd "$harness" && cargo +stable build --release --bins --tests)

export HULL_ELF=$fw/target/avr-none/release/hull.elf
export HULL_STALL_ELF=$fw/target/stall/avr-none/release/hull.elf
export HULL_EXT_ELF=$fw/target/ext/avr-none/release/hull.elf
export HULL_STALL_EXT_ELF=$fw/target/stall-ext/avr-none/release/hull.elf
for elf in "$HULL_ELF" "$HULL_EXT_ELF"; do
  echo "$elf:"
  avr-size -A "$elf" | grep -E '^\.(text|data|bss)' || true
done
if avr-nm -C "$HULL_ELF" | grep -q 'core::fmt'; then
  echo "core::fmt is linked into the firmware" >&2
fi

status=0
if [ "$what" = all ] || [ "$what" = test ]; then
  (cd "$harness" && cargo +stable test --release) || status=1
fi
if [ "$what" = all ] || [ "$what" = report ]; then
  # The budgets are for the protocol v1 build (AVR_BUDGET_ALLOW lists budgets it may still
  # exceed); the build with the extensions is reported against the same budgets, and fails on
  # those it is held to (AVR_EXT_BUDGET_ALLOW lists the others). Its traffic has the
  # extensions' own too (`--ext`: PEC on writes and reads, 16-bit commands, the extension
  # queries).
  for elf in "$HULL_ELF" "$HULL_EXT_ELF"; do
    rc=0
    elf_gate=$gate gate_var=AVR_BUDGET_GATE ext_arg=() allow=${AVR_BUDGET_ALLOW-}
    if [ "$elf" = "$HULL_EXT_ELF" ]; then
      elf_gate=${AVR_EXT_BUDGET_GATE:-$gate} gate_var=AVR_EXT_BUDGET_GATE ext_arg=(--ext)
      allow=${AVR_EXT_BUDGET_ALLOW-flash,ram,isr,b2b-isr}
    fi
    AVR_BUDGET_ALLOW=$allow "$harness/target/release/report" "${ext_arg[@]}" "$elf" || rc=$?
    if [ "$rc" = 1 ] && [ "$elf_gate" = 0 ]; then
      echo "avr-report: $elf: budgets exceeded ($gate_var=0: reported, not failed)" >&2
    elif [ "$rc" != 0 ]; then
      status=1
    fi
  done
fi
exit $status
