#!/usr/bin/env bash
# The measured figures in docs/performance.md and README.md, regenerated from the reports.
#
#   bash scripts/perf-doc.sh update                          # run the reports, rewrite the tables
#   bash scripts/perf-doc.sh update AVR_OUT RP_OUT EMU_OUT   # rewrite them from saved output
#   bash scripts/perf-doc.sh check AVR_OUT RP_OUT EMU_OUT    # exit 1 when the tables differ
#   bash scripts/perf-doc.sh rp2040-size             # the RP2040 size line, from the built ELF
#
# AVR_OUT is the standard output of scripts/avr-report.sh (mode `all` or `report`: it holds
# the simavr report's Markdown tables of both ATmega328P builds); RP_OUT holds the line
# `rp2040-size` prints; EMU_OUT the standard output of examples/rp2040-emu's `node
# bin/report.js`. scripts/test.sh's boards stage saves all three under target/perf/ and runs
# `check` on them, so the reports run once.
#
# The tables sit between marker comments, `<!-- report:NAME begin -->` and
# `<!-- report:NAME end -->`; everything between the markers is replaced:
#   avr-v1, avr-ext   the report's table of each ATmega328P build (docs/performance.md)
#   rp2040            RP2040 flash and static RAM (docs/performance.md)
#   rp2040-emu        the RP2040 emulation's budget table (docs/performance.md)
#   headline          flash and RAM of every board build (README.md)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
files=(docs/performance.md README.md)

rp2040_size() {
  local elf=examples/rp2040/target/thumbv6m-none-eabi/release/hull
  [ -f "$elf" ] || { echo "perf-doc: $elf missing: build examples/rp2040 first" >&2; exit 1; }
  size -A "$elf" \
    | awk '/^\.(boot2|vector_table|text|rodata|data|bss|uninit) /{s[$1]=$2}
           END{f=s[".boot2"]+s[".vector_table"]+s[".text"]+s[".rodata"]+s[".data"];
               r=s[".data"]+s[".bss"]+s[".uninit"];
               printf "RP2040 flash %d B, static RAM %d B (of which .uninit %d B RTT buffer)\n", f, r, s[".uninit"]}'
}

# The table of one report section, `v1` or `ext` (the section whose ELF is under
# target/ext/), and the line after it that names the worst transaction.
avr_table() {
  awk -v want="$2" '
    /^## ATmega328P budgets/ { kind = ($0 ~ /\/target\/ext\//) ? "ext" : "v1"; next }
    kind == want && /^\|/ { print; found = 1; next }
    kind == want && /^Worst transaction/ { worst = $0 }
    END { if (!found) exit 1; if (worst != "") { print ""; print worst } }' "$1" \
    || { echo "perf-doc: no $2 report table in $1" >&2; exit 1; }
}

# Thousands separators: 11182 -> 11,182.
commas() { printf '%s' "$1" | sed -e ':a' -e 's/\([0-9]\)\([0-9]\{3\}\)\($\|[^0-9]\)/\1,\2\3/;ta'; }

# A value of the report's `flash` or `static RAM` row (column 4, the 100 kHz one), in bytes.
avr_value() {
  avr_table "$1" "$2" | awk -F'|' -v row="$3" 'index($2, row) == 2 { gsub(/[^0-9]/, "", $4); print $4; exit }'
}

rp2040_table() {
  local line flash ram rtt
  line=$(grep -m1 '^RP2040 flash' "$1") || { echo "perf-doc: no RP2040 size line in $1" >&2; exit 1; }
  read -r flash ram rtt < <(printf '%s\n' "$line" | sed -n 's/^RP2040 flash \([0-9]*\) B, static RAM \([0-9]*\) B (of which .uninit \([0-9]*\) B.*/\1 \2 \3/p')
  [ -n "${rtt:-}" ] || { echo "perf-doc: cannot read '$line'" >&2; exit 1; }
  echo "| build | flash | static RAM |"
  echo "|---|---|---|"
  echo "| \`examples/rp2040\`, release, every extension | $(commas "$flash") B | $(commas "$ram") B ($(commas "$rtt") B of it the RTT log buffer) |"
}

headline_table() {
  local avr=$1 rp=$2 flash ram
  echo "| board build | flash | static RAM |"
  echo "|---|---|---|"
  flash=$(avr_value "$avr" v1 "flash"); ram=$(avr_value "$avr" v1 "static RAM")
  echo "| ATmega328P (Arduino Nano), protocol v1 | $(commas "$flash") B | $(commas "$ram") B |"
  flash=$(avr_value "$avr" ext "flash"); ram=$(avr_value "$avr" ext "static RAM")
  echo "| ATmega328P (Arduino Nano), every extension (\`--features ext\`) | $(commas "$flash") B | $(commas "$ram") B |"
  rp2040_table "$rp" | tail -n 1 | sed 's/`examples\/rp2040`, release, every extension/RP2040 (Raspberry Pi Pico), every extension/'
}

# The RP2040 emulation report's table.
emu_table() {
  grep '^|' "$1" || { echo "perf-doc: no RP2040 emulation table in $1" >&2; exit 1; }
}

# Writes every block into dir/NAME.
render_blocks() {
  local avr=$1 rp=$2 emu=$3 dir=$4
  avr_table "$avr" v1 > "$dir/avr-v1"
  avr_table "$avr" ext > "$dir/avr-ext"
  rp2040_table "$rp" > "$dir/rp2040"
  emu_table "$emu" > "$dir/rp2040-emu"
  headline_table "$avr" "$rp" > "$dir/headline"
}

# Prints `file` with each marked block replaced by dir/NAME.
splice() {
  local file=$1 dir=$2
  awk -v dir="$dir" '
    match($0, /^<!-- report:[a-z0-9-]+ begin -->$/) {
      name = $0; sub(/^<!-- report:/, "", name); sub(/ begin -->$/, "", name)
      print
      path = dir "/" name
      if ((getline line < path) <= 0) { print "perf-doc: no block " name > "/dev/stderr"; exit 2 }
      do { print line } while ((getline line < path) > 0)
      close(path)
      skipping = 1; next
    }
    skipping && $0 == "<!-- report:" name " end -->" { skipping = 0; print; next }
    skipping { next }
    { print }
    END { if (skipping) { print "perf-doc: unterminated block " name > "/dev/stderr"; exit 2 } }' "$file"
}

mode=${1:-}
case "$mode" in
  rp2040-size)
    rp2040_size
    exit 0
    ;;
  update | check) ;;
  *)
    sed -n '2,9p' "$0" >&2
    exit 2
    ;;
esac

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
if [ "$mode" = update ] && [ $# -eq 1 ]; then
  mkdir -p target/perf
  (cd examples/rp2040 && cargo build --release)
  rp2040_size > target/perf/rp2040.txt
  # As scripts/test.sh runs it (the same allowed budgets: the table says which).
  (cd examples/rp2040-emu && RP2040_BUDGET_ALLOW=${RP2040_BUDGET_ALLOW-} node bin/report.js) \
    > target/perf/rp2040-emu.txt || true
  AVR_BUDGET_GATE=0 bash scripts/avr-report.sh report > target/perf/avr-report.txt
  set -- "$mode" target/perf/avr-report.txt target/perf/rp2040.txt target/perf/rp2040-emu.txt
fi
[ $# -eq 4 ] || { sed -n '2,9p' "$0" >&2; exit 2; }
render_blocks "$2" "$3" "$4" "$tmp"

status=0
for f in "${files[@]}"; do
  grep -q '^<!-- report:[a-z0-9-]* begin -->$' "$f" \
    || { echo "perf-doc: $f has no report block" >&2; exit 1; }
  splice "$f" "$tmp" > "$tmp/new"
  if [ "$mode" = update ]; then
    if cmp -s "$f" "$tmp/new"; then
      echo "perf-doc: $f unchanged"
    else
      cp "$tmp/new" "$f"
      echo "perf-doc: $f updated"
    fi
  elif ! diff -u "$f" "$tmp/new"; then
    echo "perf-doc: $f disagrees with the reports: run 'bash scripts/perf-doc.sh update'" >&2
    status=1
  fi
done
[ "$mode" = check ] && [ $status = 0 ] && echo "perf-doc: ${files[*]} agree with the reports"
exit $status
