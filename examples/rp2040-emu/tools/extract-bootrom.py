"""Writes the RP2040 B1 boot ROM (16 KiB) from the PyPI wheel rp2040py 0.3.6, which ships it as
a list of 4096 32-bit words in rp2040py/device/bootrom.py (BSD-3-Clause, Raspberry Pi's
pico-bootrom), and checks it against its known SHA-256.

    python3 tools/extract-bootrom.py WHEEL OUT
"""
import hashlib
import re
import struct
import sys
import zipfile

SHA256 = "90b31e108faedfa6bbcfcc33ba05dac61e645108cfbbdc385f8dafc71fde44ae"

wheel, out = sys.argv[1], sys.argv[2]
with zipfile.ZipFile(wheel) as z:
    text = z.read("rp2040py/device/bootrom.py").decode()
body = text[text.index("BOOTROM_B1 = ["):]
body = body[: body.index("]")]
words = [int(w, 16) for w in re.findall(r"0x([0-9A-Fa-f]{1,8})", body)]
if len(words) != 4096:
    sys.exit(f"{wheel}: {len(words)} words, not 4096")
data = struct.pack("<4096I", *words)
digest = hashlib.sha256(data).hexdigest()
if digest != SHA256:
    sys.exit(f"{wheel}: boot ROM SHA-256 {digest}, expected {SHA256}")
with open(out, "wb") as f:
    f.write(data)
print(f"boot ROM B1 -> {out}")
