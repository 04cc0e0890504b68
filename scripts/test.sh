#!/usr/bin/env bash
# The project's whole test suite, as CI runs it (after scripts/setup.sh):
#
#   bash scripts/test.sh            # everything
#   bash scripts/test.sh core       # the library and its simulation crate (sim/): fmt, clippy, tests, no_std builds
#   bash scripts/test.sh cli        # the `hull` command-line tool
#   bash scripts/test.sh cross      # `hull` built for the Pi (aarch64), run under qemu
#   bash scripts/test.sh python     # the Python package: wheel, pytest over the virtual hull
#
# Stages: core, cli, cross, python, fuzz, boards. FUZZ_SECONDS (default 30) bounds each fuzz target's run.
set -euo pipefail
cd "$(dirname "$0")/.."
stages=("${@:-core cli cross python fuzz boards}")
stages=(${stages[*]})
FUZZ_SECONDS=${FUZZ_SECONDS:-30}

say() { printf '\n== test [%ds]: %s\n' "$SECONDS" "$*"; }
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
  say "simulation crate (sim/, hull-sim): clippy, tests, docs, with and without ext"
  cargo clippy -p hull-sim --all-targets --features ext -- -D warnings
  cargo clippy -p hull-sim --all-targets -- -D warnings
  cargo test -p hull-sim --features ext
  cargo test -p hull-sim
  RUSTDOCFLAGS="-D warnings" cargo doc -p hull-sim --no-deps --features ext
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
  say "documentation: every link and file reference resolves"
  bash scripts/check-links.sh
  say "package: cargo package without warnings (it builds the packaged crate), publish dry run"
  mkdir -p target/perf
  cargo package 2>&1 | tee target/perf/package.log
  if grep -q '^warning' target/perf/package.log; then
    echo "cargo package warned (target/perf/package.log)" >&2
    exit 1
  fi
  cargo publish --dry-run 2>&1 | tee target/perf/publish.log
  if grep '^warning' target/perf/publish.log | grep -qv 'aborting upload due to dry run'; then
    echo "cargo publish --dry-run warned (target/perf/publish.log)" >&2
    exit 1
  fi
fi

if want cli; then
  say "hull CLI (cli/): clippy, unit and end-to-end tests over --virtual, docs"
  cargo clippy -p hull-cli --all-targets -- -D warnings
  cargo test -p hull-cli
  RUSTDOCFLAGS="-D warnings" cargo doc -p hull-cli --no-deps
fi

if want cross; then
  say "hull CLI for the Pi: aarch64-unknown-linux-gnu (.cargo/config.toml: cross linker, qemu runner)"
  cargo build --release -p hull-cli --target aarch64-unknown-linux-gnu
  pi_hull=target/aarch64-unknown-linux-gnu/release/hull
  qemu-aarch64 -L /usr/aarch64-linux-gnu "$pi_hull" --help >/dev/null
  out=$(qemu-aarch64 -L /usr/aarch64-linux-gnu "$pi_hull" --virtual --json status)
  echo "$out"
  [ "$out" = '{"type":"status","raw":33,"flags":["CANNON_READY","BATTERY_RELAY"]}' ]
  glibc=$(aarch64-linux-gnu-objdump -T "$pi_hull" | grep -o 'GLIBC_[0-9.]*' | sort -uV | tail -n1)
  echo "hull for aarch64 needs $glibc or later"
fi

if want python; then
  say "Python package (python/): clippy, one abi3 wheel (maturin), pytest over the virtual hull"
  cargo clippy -p hull-py --all-targets -- -D warnings
  rm -rf target/python-wheel target/python-venv
  python3 -m maturin build --release --manifest-path python/Cargo.toml --out target/python-wheel
  python3 -m venv --system-site-packages target/python-venv  # pytest from scripts/setup.sh
  target/python-venv/bin/pip install --quiet --no-deps --force-reinstall target/python-wheel/*.whl
  # Run outside python/ so that the installed wheel is imported, not the source folder.
  # pytest exits 5 when it collects no test, which fails this stage too.
  (cd python/tests && ../../target/python-venv/bin/python -m pytest -q -p no:cacheprovider .)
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
  mkdir -p target/perf
  bash scripts/perf-doc.sh rp2040-size | tee target/perf/rp2040.txt
  say "porting guide: its rp2040-hal and embassy-rp recipes compile, and are what it shows"
  (cd examples/porting-recipes && cargo fmt -- --check \
     && cargo clippy --target thumbv6m-none-eabi -- -D warnings)
  bash scripts/check-recipes.sh
  say "RP2040 firmware in rp2040js: I2C target model tests, emulation suite, budget report"
  # RP2040_BUDGET_ALLOW lists budgets the report may print as missed without failing (default:
  # none: every budget is gated).
  # The script player reads scripts through the host's parser (sim/'s hull-script-json).
  cargo build -p hull-sim --bin hull-script-json
  export HULL_SCRIPT_JSON=$PWD/target/debug/hull-script-json
  (cd examples/rp2040-emu && node --test test/)
  (cd examples/rp2040-emu && RP2040_BUDGET_ALLOW=${RP2040_BUDGET_ALLOW-} node bin/report.js) \
    | tee target/perf/rp2040-emu.txt
  say "ATmega328P firmware and simavr harness: rustfmt, harness clippy"
  (cd examples/atmega328p && cargo +stable fmt -- --check)
  (cd examples/simavr-harness && cargo +stable fmt -- --check \
     && cargo +stable clippy --release --all-targets -- -D warnings)
  say "ATmega328P firmware: build, emulation suite in simavr, budget report"
  # The v1 build fails CI on any budget it exceeds (flash, RAM, the interrupt average and the
  # stretch on spaced and on back-to-back traffic, no write of a burst refused, the E-stop
  # latency, no core::fmt); the `ext` build on those it is held to (see avr-report.sh).
  # Its stdout (the report's tables) is kept for the check below.
  AVR_BUDGET_GATE=${AVR_BUDGET_GATE:-1} bash scripts/avr-report.sh | tee target/perf/avr-report.txt
  say "docs/performance.md and README.md hold the figures the reports just printed"
  bash scripts/perf-doc.sh check target/perf/avr-report.txt target/perf/rp2040.txt \
    target/perf/rp2040-emu.txt
fi

say "all stages passed: ${stages[*]}"
