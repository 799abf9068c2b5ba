#!/usr/bin/env python3
"""Writes fixtures/images/sky.png: a 320x240 image with nobody in it (a blue sky gradient with a
few soft seeded clouds and mild seeded pixel noise), the negative case of the nn tests
(poseflag / handflag must be low). Deterministic: a fixed LCG seed, integer arithmetic only,
plain zlib PNG writer (no third-party modules)."""
import struct, sys, zlib

W, H = 320, 240
state = 12345
def rnd():  # 31-bit LCG (numerical recipes constants), same on every platform
    global state
    state = (state * 1103515245 + 12345) & 0x7FFFFFFF
    return state

clouds = [(rnd() % W, rnd() % (H // 2), 20 + rnd() % 40) for _ in range(5)]
rows = []
for y in range(H):
    row = bytearray([0])  # filter type 0
    for x in range(W):
        t = y * 255 // (H - 1)
        r, g, b = 70 + t * 90 // 255, 130 + t * 80 // 255, 220 + t * 30 // 255
        for cx, cy, cr in clouds:
            d2 = (x - cx) ** 2 + 4 * (y - cy) ** 2
            if d2 < cr * cr:
                w = 255 - d2 * 255 // (cr * cr)
                r, g, b = (r * (255 - w) + 245 * w) // 255, (g * (255 - w) + 245 * w) // 255, (b * (255 - w) + 250 * w) // 255
        n = rnd() % 7 - 3
        row += bytes(max(0, min(255, v + n)) for v in (r, g, b))
    rows.append(bytes(row))

def chunk(tag, data):
    c = struct.pack(">I", len(data)) + tag + data
    return c + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", W, H, 8, 2, 0, 0, 0))
png += chunk(b"IDAT", zlib.compress(b"".join(rows), 9)) + chunk(b"IEND", b"")
out = sys.argv[1] if len(sys.argv) > 1 else "fixtures/images/sky.png"
open(out, "wb").write(png)
print(out, len(png), "bytes")
