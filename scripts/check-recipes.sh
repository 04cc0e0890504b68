#!/usr/bin/env bash
# The porting guide's HAL recipes are compiled code: each code block of docs/porting.md that
# follows a line `<!-- recipe: FILE N -->` must be the N-th region (from 1) of FILE between a
# `// recipe begin` and a `// recipe end` line, its common indentation removed. FILE is
# relative to the repository; examples/porting-recipes holds the files, and CI checks them
# with `cargo check --target thumbv6m-none-eabi` there.
#
#   bash scripts/check-recipes.sh     # exit 1 when a block differs from its source
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
python3 - "$root" <<'PY'
import pathlib, re, sys, textwrap
root = pathlib.Path(sys.argv[1])
doc = (root / "docs/porting.md").read_text().splitlines()
bad = 0
seen = 0
for i, line in enumerate(doc):
    m = re.fullmatch(r"<!-- recipe: (\S+) (\d+) -->", line.strip())
    if not m:
        continue
    seen += 1
    path, n = m.group(1), int(m.group(2))
    # the code block after the marker
    j = i + 1
    while j < len(doc) and not doc[j].startswith("```"):
        j += 1
    k = j + 1
    while k < len(doc) and not doc[k].startswith("```"):
        k += 1
    block = "\n".join(doc[j + 1:k])
    src = (root / path).read_text().splitlines()
    regions, cur = [], None
    for s in src:
        if s.strip() == "// recipe begin":
            cur = []
        elif s.strip() == "// recipe end":
            regions.append(textwrap.dedent("\n".join(cur)))
            cur = None
        elif cur is not None:
            cur.append(s)
    if n > len(regions):
        print(f"check-recipes: {path} has no region {n}")
        bad += 1
    elif regions[n - 1] != block:
        print(f"check-recipes: docs/porting.md line {j + 1}: the block differs from {path} region {n}")
        bad += 1
if seen == 0:
    print("check-recipes: no recipe markers in docs/porting.md")
    bad += 1
if bad:
    sys.exit(1)
print(f"check-recipes: {seen} recipe blocks match their sources")
PY
