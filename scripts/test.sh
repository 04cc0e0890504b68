#!/usr/bin/env bash
# The project's whole test suite, as CI runs it (after scripts/setup.sh):
#
#   bash scripts/test.sh            # everything
#   bash scripts/test.sh core       # just the library: fmt, clippy, tests, no_std builds
#
# Stages: core, fuzz, boards. FUZZ_SECONDS (default 30) bounds each fuzz target's run.
set -euo pipefail
cd "$(dirname "$0")/.."
stages=("${@:-core fuzz boards}")
stages=(${stages[*]})
FUZZ_SECONDS=${FUZZ_SECONDS:-30}

say() { printf '\n== test: %s\n' "$*"; }
want() { local s; for s in "${stages[@]}"; do [ "$s" = "$1" ] && return 0; done; return 1; }

if want core; then
  say "rustfmt"
  cargo fmt --all -- --check
  say "clippy (all targets, all features, warnings are errors)"
  cargo clippy --all-targets --all-features -- -D warnings
  cargo clippy --all-targets -- -D warnings
  cargo clippy --all-targets --no-default-features -- -D warnings
  say "tests (unit, integration, property, doc)"
  cargo test --all-features
  say "tests without the ext feature (protocol v1 only, as the ATmega328P budget build)"
  cargo test --no-default-features
  say "docs build without warnings"
  RUSTDOCFLAGS="-D warnings" cargo doc --no-deps --all-features
  say "no_std: thumbv6m-none-eabi"
  cargo build --lib --target thumbv6m-none-eabi
  cargo build --lib --target thumbv6m-none-eabi --features defmt
  cargo build --lib --target thumbv6m-none-eabi --features async  # the async driver on an MCU
  cargo build --lib --target thumbv6m-none-eabi --no-default-features
  say "no_std: avr-none (atmega328p, nightly, build-std core)"
  RUSTFLAGS="-C target-cpu=atmega328p" cargo +nightly build --lib --release \
    --target avr-none -Zbuild-std=core --target-dir target/avr-core
  say "benches compile"
  cargo bench --no-run
fi

if want fuzz; then
  say "fuzz crate: its seed corpora are current and pass the invariants"
  (cd fuzz && cargo +nightly test --quiet)
  for t in decode controller; do
    say "fuzz $t for ${FUZZ_SECONDS}s"
    (cd fuzz && cargo +nightly fuzz run "$t" -- -max_total_time="$FUZZ_SECONDS" -rss_limit_mb=2048)
  done
fi

if want boards; then
  say "RP2040 firmware (stable, thumbv6m-none-eabi): build and size"
  (cd examples/rp2040 && cargo fmt -- --check && cargo build --release)
  size -A examples/rp2040/target/thumbv6m-none-eabi/release/hull \
    | awk '/^\.(boot2|vector_table|text|rodata|data|bss|uninit) /{s[$1]=$2}
           END{f=s[".boot2"]+s[".vector_table"]+s[".text"]+s[".rodata"]+s[".data"];
               r=s[".data"]+s[".bss"]+s[".uninit"];
               printf "RP2040 flash %d B, static RAM %d B (of which .uninit %d B RTT buffer)\n", f, r, s[".uninit"]}'
  say "RP2040 firmware in rp2040js: I2C target model tests, emulation suite, budget report"
  # RP2040_BUDGET_ALLOW lists budgets the report may print as missed without failing (default:
  # rd_req, the one the board does not meet yet); empty gates them all.
  (cd examples/rp2040-emu && node --test test/ \
     && RP2040_BUDGET_ALLOW=${RP2040_BUDGET_ALLOW-rd_req} node bin/report.js)
  say "ATmega328P firmware and simavr harness: rustfmt, harness clippy"
  (cd examples/atmega328p && cargo +stable fmt -- --check)
  (cd examples/simavr-harness && cargo +stable fmt -- --check \
     && cargo +stable clippy --release --all-targets -- -D warnings)
  say "ATmega328P firmware: build, emulation suite in simavr, budget report"
  # The v1 build fails CI on any budget it exceeds (flash, RAM, the interrupt average, the
  # stretch, the E-stop latency, no core::fmt); the `ext` build on every budget but flash,
  # which it does not meet (issue 4).
  AVR_BUDGET_GATE=${AVR_BUDGET_GATE:-1} bash scripts/avr-report.sh
fi

say "all stages passed: ${stages[*]}"
