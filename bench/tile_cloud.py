#!/usr/bin/env python3
"""Writes a binary little-endian PLY of exactly N points by tiling copies of an
input cloud side by side along x (same density, so per-point work is constant).
Usage: tile_cloud.py IN.ply N OUT.ply   (IN must be binary_little_endian with float x y z first)."""
import struct
import sys


def read_xyz(path):
    data = open(path, "rb").read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    count, props = 0, []
    for line in header:
        parts = line.split()
        if parts[:2] == ["element", "vertex"]:
            count = int(parts[2])
        elif parts and parts[0] == "property" and count and len(props) >= 0:
            props.append(parts[1])
    sizes = {"float": 4, "uchar": 1, "double": 8, "int": 4, "uint": 4, "short": 2, "ushort": 2, "char": 1}
    stride = sum(sizes[p] for p in props)
    body = data[end:]
    pts = []
    for i in range(count):
        pts.append(struct.unpack_from("<fff", body, i * stride))
    return pts


def main():
    src, n, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    pts = read_xyz(src)
    xs = [p[0] for p in pts]
    width = (max(xs) - min(xs)) * 1.1
    with open(out, "wb") as f:
        f.write(("ply\nformat binary_little_endian 1.0\nelement vertex %d\n"
                 "property float x\nproperty float y\nproperty float z\nend_header\n" % n).encode())
        chunk = bytearray()
        for i in range(n):
            x, y, z = pts[i % len(pts)]
            chunk += struct.pack("<fff", x + width * (i // len(pts)), y, z)
            if len(chunk) > 1 << 20:
                f.write(chunk)
                chunk = bytearray()
        f.write(chunk)


if __name__ == "__main__":
    main()
