#!/usr/bin/env bash
# Every relative link and file reference in the documentation resolves:
#
#   bash scripts/check-links.sh
#
# - Markdown links `[text](path)` and `[text](path#anchor)` in README.md, CHANGELOG.md,
#   docs/*.md and the example crates' README.md files: the file (or directory) exists, and
#   an anchor into a Markdown file names one of its headings (GitHub's heading ids).
# - Repository paths in backticks in those files (`examples/scripts/`, `src/target.rs`, …):
#   the file exists.
# - References to docs/*.md anywhere in the sources, examples, tests and scripts: the file
#   exists.
# Web links (http, https, mailto) are not fetched.
set -euo pipefail
cd "$(dirname "$0")/.."

docs=(README.md CHANGELOG.md docs/*.md examples/*/README.md)
bad=0
fail() { echo "check-links: $*" >&2; bad=1; }

# GitHub's id of each heading of a Markdown file, one per line.
anchors() {
  grep -E '^#{1,6} ' "$1" | sed -E 's/^#+ +//' | tr '[:upper:]' '[:lower:]' \
    | sed -E 's/[^[:alnum:] _-]//g; s/ /-/g'
}

for f in "${docs[@]}"; do
  [ -f "$f" ] || continue
  dir=$(dirname "$f")
  # Markdown links, outside code blocks.
  while IFS= read -r target; do
    case "$target" in
      http://* | https://* | mailto:*) continue ;;
    esac
    path=${target%%#*}
    anchor=
    [ "$path" != "$target" ] && anchor=${target#*#}
    if [ -z "$path" ]; then
      resolved=$f
    else
      resolved=$dir/$path
      [ -e "$resolved" ] || { fail "$f: link to $target: no such file"; continue; }
    fi
    if [ -n "$anchor" ] && [ -f "$resolved" ] && [[ "$resolved" == *.md ]]; then
      anchors "$resolved" | grep -qxF -- "$anchor" \
        || fail "$f: link to $target: no heading with id '$anchor' in $resolved"
    fi
  done < <(awk '/^```/ { code = !code; next } !code' "$f" \
    | grep -oE '\]\([^) ]+\)' | sed -E 's/^\]\(//; s/\)$//')
  # Repository paths in backticks (relative to the repository root, or to the file's crate).
  while IFS= read -r ref; do
    ref=${ref%%:*}
    [ -e "$ref" ] || [ -e "$dir/$ref" ] || fail "$f: file reference \`$ref\`: no such file"
  done < <(grep -oE '`(src|docs|examples|scripts|tests|fuzz|benches|\.ci)/[A-Za-z0-9_./-]*`' "$f" \
    | tr -d '`' | grep -v '\*' || true)
done

# docs/*.md cited in code comments, examples, tests, scripts and the manifest.
while IFS= read -r ref; do
  [ -e "$ref" ] || fail "a reference to $ref: no such file"
done < <(grep -rhoE 'docs/[A-Za-z0-9_-]+\.md' src tests examples benches fuzz scripts Cargo.toml \
  --include='*.rs' --include='*.toml' --include='*.sh' --include='*.hull' --include='*.md' \
  --exclude-dir=target 2>/dev/null | sort -u)

[ $bad = 0 ] && echo "check-links: every link and file reference resolves"
exit $bad
