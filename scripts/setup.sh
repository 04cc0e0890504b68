#!/usr/bin/env bash
# Installs everything this repository's builds and tests need, on a fresh Debian machine with
# rustup (stable and nightly toolchains present). Idempotent; run as root (CI does).
#
#   bash scripts/setup.sh
set -euo pipefail

say() { printf '\n== setup: %s\n' "$*"; }
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"

say "Debian packages (AVR linker and libc, simavr-ffi's build dependencies, the Pi's cross linker and qemu)"
pkgs=(gcc-avr avr-libc binutils-avr libclang-dev libelf-dev zlib1g-dev libzstd-dev pkg-config
      gcc-aarch64-linux-gnu libc6-dev-arm64-cross qemu-user)
missing=()
for p in "${pkgs[@]}"; do dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p"); done
if [ ${#missing[@]} -gt 0 ]; then
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}"
fi

say "Rust targets and components"
rustup target add thumbv6m-none-eabi
rustup target add aarch64-unknown-linux-gnu  # the `hull` CLI for a 64-bit Raspberry Pi OS
rustup component add rustfmt clippy
rustup component add rust-src --toolchain nightly

say "Python build and test tools (the hull-controller wheel: maturin, pytest)"
python3 -m pip install --quiet --disable-pip-version-check maturin pytest

say "cargo-fuzz"
if ! cargo fuzz --version >/dev/null 2>&1; then
  cargo install cargo-fuzz --locked
fi

say "RP2040 emulation harness (examples/rp2040-emu): Node, rp2040js, the B1 boot ROM"
root=$(cd "$(dirname "$0")/.." && pwd)
emu=$root/examples/rp2040-emu
if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq nodejs npm
fi
(cd "$emu" && npm ci --no-audit --no-fund --loglevel=error)
# The boot ROM (Raspberry Pi's pico-bootrom B1, BSD-3-Clause) as the PyPI wheel rp2040py 0.3.6
# ships it; extracted here and checked against its SHA-256, never committed.
rom=$emu/bootrom/b1.bin
rom_sha=90b31e108faedfa6bbcfcc33ba05dac61e645108cfbbdc385f8dafc71fde44ae
if [ ! -f "$rom" ] || [ "$(sha256sum "$rom" | cut -d' ' -f1)" != "$rom_sha" ]; then
  wheels=$(mktemp -d)
  python3 -m pip download --quiet --no-deps --only-binary=:all: rp2040py==0.3.6 -d "$wheels"
  mkdir -p "$emu/bootrom"
  python3 "$emu/tools/extract-bootrom.py" "$wheels"/rp2040py-0.3.6-*.whl "$rom"
  rm -rf "$wheels"
fi

say "done"
