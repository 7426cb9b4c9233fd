#!/usr/bin/env python3
"""Writes the hand-made seeds of the fuzz corpora (fuzz/corpus/NAME/seed-*).

Real-world oddities a reader must survive: CRLF binary PLY, short and double
properties, NaN in ASCII, faces before vertices, huge counts, every PCD
encoding (binary_compressed with a hand-made LZF stream), XYZ with commas and
extra columns. Deterministic: running it again writes the same bytes.
The record seeds are a real lab record (a 400-point sheet embedded with w = 4)
and the basis and features cut from it, plus a small valid asset signature;
the first byte of each is the record target's selector.

  fuzz/make_seeds.py [--lab build/lab/pointmark-lab] [CORPUS_DIR]
      (default corpus: fuzz/corpus next to this file; without --lab the
      record seeds are left as they are)
"""
import argparse
import hashlib
import os
import random
import struct
import subprocess
import tempfile
import zlib

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "corpus")


def write(target, name, data):
    d = os.path.join(ROOT, target)
    os.makedirs(d, exist_ok=True)
    if isinstance(data, str):
        data = data.encode()
    with open(os.path.join(d, "seed-" + name), "wb") as f:
        f.write(data)


def points(n, seed):
    rng = random.Random(seed)
    return [(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)) for _ in range(n)]


def ply_header(fmt, n, props, extra="", eol="\n"):
    lines = ["ply", "format %s 1.0" % fmt, "comment made by make_seeds.py"]
    lines += extra.splitlines() if extra else []
    lines.append("element vertex %d" % n)
    lines += ["property %s %s" % (t, name) for t, name in props]
    return eol.join(lines + ["end_header"]) + eol


def ply_seeds():
    pts = points(12, 1)
    xyz = [("float", "x"), ("float", "y"), ("float", "z")]
    body = "".join("%.6f %.6f %.6f\n" % p for p in pts)
    write("ply", "ascii", ply_header("ascii", len(pts), xyz) + body)
    body = b"".join(struct.pack("<3f", *p) for p in pts)
    write("ply", "binary-le", ply_header("binary_little_endian", len(pts), xyz).encode() + body)
    body = b"".join(struct.pack(">3f", *p) for p in pts)
    write("ply", "binary-be", ply_header("binary_big_endian", len(pts), xyz).encode() + body)
    # CRLF header before binary data, as some Windows exporters write it.
    body = b"".join(struct.pack("<3f", *p) for p in pts)
    write("ply", "crlf-binary", ply_header("binary_little_endian", len(pts), xyz, eol="\r\n").encode() + body)
    # double positions, short and uchar attributes, colors.
    props = [("double", "x"), ("double", "y"), ("double", "z"), ("short", "intensity"),
             ("uchar", "red"), ("uchar", "green"), ("uchar", "blue")]
    body = b"".join(struct.pack("<3dh3B", *p, i * 7 - 40, i * 20, 255 - i, 9) for i, p in enumerate(pts))
    write("ply", "double-short-rgb", ply_header("binary_little_endian", len(pts), props).encode() + body)
    # NaN and inf in ASCII.
    write("ply", "ascii-nan", ply_header("ascii", 3, xyz) + "0 0 0\nnan 1 2\n1 inf 0\n")
    # Faces before vertices, with a list property.
    hdr = ("ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int vertex_indices\n"
           "element vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n")
    write("ply", "faces-first", hdr + "3 0 1 2\n0 0 0\n1 0 0\n0 1 0\n")
    # A count far beyond the bytes that follow.
    write("ply", "huge-count", ply_header("binary_little_endian", 4_000_000_000, xyz).encode() +
          struct.pack("<3f", 1, 2, 3))
    # obj_info, normals, an unknown element after the vertices.
    props = xyz + [("float", "nx"), ("float", "ny"), ("float", "nz")]
    body = "".join("%.5f %.5f %.5f 0 0 1\n" % p for p in pts[:4])
    write("ply", "normals-objinfo", ply_header("ascii", 4, props, extra="obj_info scanner x") + body)


def pcd_header(fields, sizes, types, n, data):
    return ("# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n"
            "FIELDS %s\nSIZE %s\nTYPE %s\nCOUNT %s\nWIDTH %d\nHEIGHT 1\n"
            "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS %d\nDATA %s\n" %
            (" ".join(fields), " ".join(map(str, sizes)), " ".join(types),
             " ".join("1" for _ in fields), n, n, data))


def lzf_literals(data):
    """An LZF stream of literal runs only (control byte n < 32: n + 1 bytes)."""
    out = bytearray()
    for i in range(0, len(data), 32):
        chunk = data[i:i + 32]
        out.append(len(chunk) - 1)
        out += chunk
    return bytes(out)


def pcd_seeds():
    pts = points(10, 2)
    f3 = (["x", "y", "z"], [4, 4, 4], ["F", "F", "F"])
    write("pcd", "ascii", pcd_header(*f3, len(pts), "ascii") + "".join("%.6f %.6f %.6f\n" % p for p in pts))
    write("pcd", "binary", pcd_header(*f3, len(pts), "binary").encode() +
          b"".join(struct.pack("<3f", *p) for p in pts))
    # binary_compressed stores fields one after another (all x, then y, then z).
    soa = b"".join(struct.pack("<%df" % len(pts), *[p[k] for p in pts]) for k in range(3))
    comp = lzf_literals(soa)
    write("pcd", "binary-compressed", pcd_header(*f3, len(pts), "binary_compressed").encode() +
          struct.pack("<II", len(comp), len(soa)) + comp)
    # rgb packed in a float, intensity as a short, a NaN point (organized scans have them).
    fields = (["x", "y", "z", "rgb", "intensity"], [4, 4, 4, 4, 2], ["F", "F", "F", "F", "I"])
    rows = []
    for i, p in enumerate(pts):
        rgb = struct.unpack("<f", struct.pack("<I", (i * 20) << 16 | 128 << 8 | 7))[0]
        rows.append("%.6f %.6f %.6f %r %d\n" % (p[0], p[1], p[2], rgb, i))
    rows.append("nan nan nan 0 0\n")
    write("pcd", "ascii-rgb-nan", pcd_header(*fields, len(rows), "ascii") + "".join(rows))
    # A declared size that would expand far beyond the file (a bomb in miniature).
    write("pcd", "compressed-bomb", pcd_header(*f3, 1000000, "binary_compressed").encode() +
          struct.pack("<II", 4, 12000000) + b"\x00\x00\xe0\xff")
    # PCD with double fields and padding.
    fields = (["x", "y", "z", "_"], [8, 8, 8, 4], ["F", "F", "F", "U"])
    write("pcd", "double-padding", pcd_header(*fields, 3, "binary").encode() +
          b"".join(struct.pack("<3dI", *p, 0) for p in pts[:3]))


def xyz_seeds():
    pts = points(10, 3)
    write("xyz", "plain", "".join("%.6f %.6f %.6f\n" % p for p in pts))
    write("xyz", "commas-crlf", "".join("%.6f,%.6f,%.6f\r\n" % p for p in pts))
    write("xyz", "extra-columns", "".join("%.4f %.4f %.4f 0 0 1 200 100 50\n" % p for p in pts))
    write("xyz", "comments-nan", "# header\n1 2 3\n\nnan 0 0\n4 5 6 # tail\n")
    write("xyz", "exponents", "1e-300 -2.5E+3 +7\n.5 -.5 5.\n0x1p3 1 2\n")


def correspondence_seeds():
    rng = random.Random(4)
    rows = []
    for _ in range(6):
        o = [rng.uniform(-1, 1) for _ in range(3)]
        s = [2 * v + 0.1 for v in o]
        rows.append(" ".join("%.9g" % v for v in o + s))
    write("correspondences", "six-pairs", "# original suspect\n" + "\n".join(rows) + "\n")
    write("correspondences", "commas-crlf", "1,2,3,4,5,6\r\n7,8,9,1,2,3\r\n")
    write("correspondences", "coplanar", "0 0 0 0 0 0\n1 0 0 1 0 0\n0 1 0 0 1 0\n1 1 0 1 1 0\n")
    write("correspondences", "bad-count", "1 2 3 4 5\n")
    write("correspondences", "non-finite", "1 2 3 4 5 nan\n1e999 0 0 0 0 0\n")


def bearer_seeds():
    # Odd first byte: the target appends the real token.
    write("bearer", "real-token", "\x01Bearer ")
    write("bearer", "case-spaces-cr", "\x03bEaReR    ")
    write("bearer", "no-scheme", "\x00pmk_AAAA")
    write("bearer", "basic", "\x00Basic dXNlcjpwYXNz")
    write("bearer", "empty-token", "\x00Bearer    \r")
    write("bearer", "tab", "\x01Bearer\t")


def sheet_ply(path):
    import math
    rng = random.Random(5)
    pts = []
    for i in range(20):
        for j in range(20):
            x = i / 19 + rng.uniform(-0.01, 0.01)
            y = j / 19 + rng.uniform(-0.01, 0.01)
            pts.append((x, y, 0.1 * math.sin(3 * x) * math.cos(2 * y)))
    with open(path, "wb") as f:
        f.write(ply_header("binary_little_endian", len(pts),
                           [("float", "x"), ("float", "y"), ("float", "z")]).encode())
        f.write(b"".join(struct.pack("<3f", *p) for p in pts))


def record_seeds(lab):
    def w(name, selector, data):
        write("record", name, bytes([selector]) + data)

    with tempfile.TemporaryDirectory() as tmp:
        sheet, key, rec_path = (os.path.join(tmp, n) for n in ("sheet.ply", "key", "r.rec"))
        sheet_ply(sheet)
        with open(key, "wb") as f:
            f.write(b"fuzz seed key")
        subprocess.run([lab, "embed", "--in", sheet, "--out", os.path.join(tmp, "m.ply"),
                        "--key-file", key, "--record", rec_path, "--bits", "4", "--quiet"],
                       check=True, stdout=subprocess.DEVNULL)
        rec = open(rec_path, "rb").read()
        feats = open(rec_path + ".features", "rb").read()
    w("record-with-bases", 0, rec)
    w("record-with-bases-sealed", 4, rec)
    # The layout (docs/record-format.md): 255 fixed bytes in version 1, 271
    # in version 2 (the copy nonce), then the patches.
    (version,) = struct.unpack_from("<I", rec, 8)
    off = 255 + (16 if version >= 2 else 0)
    (patch_count,) = struct.unpack_from("<I", rec, off)
    off += 4
    for _ in range(patch_count):
        (n,) = struct.unpack_from("<I", rec, off)
        off += 4 + 4 * n
    flags = struct.unpack_from("<I", rec, 12)[0]
    body = rec[:12] + struct.pack("<I", flags & ~1) + rec[16:off]
    w("record-no-bases", 0, body + hashlib.sha256(body).digest())
    # The first basis body as a cache blob.
    a, m, _ = struct.unpack_from("<3I", rec, off)
    basis = b"PMBASIS1" + struct.pack("<I", 1) + rec[off:off + 12 + 8 * m + 4 * a * m]
    basis += hashlib.sha256(basis).digest()
    w("basis", 1, basis)
    w("basis-sealed", 5, basis)
    w("features", 2, feats)
    w("features-sealed", 6, feats)
    # A valid signature: level 2 (voxel = 2 x spacing), 2 descriptors.
    spacing = 0.01
    fixed = struct.pack("<iiddddqiI3d", 2, 8, 2.5, spacing, 2 * spacing, 1.7, 400, 90, 2,
                        0.5, 0.5, 0.0)
    pos = struct.pack("<6f", 0.1, 0.2, 0.3, -0.1, -0.2, -0.3)
    desc = struct.pack("<66f", *[float(i % 7) for i in range(66)])
    total = 20 + len(fixed) + len(pos) + len(desc) + 4
    sig = b"PMSIGNAT" + struct.pack("<IQ", 1, total) + fixed + pos + desc
    sig += struct.pack("<I", zlib.crc32(sig))
    w("signature", 3, sig)
    w("signature-sealed", 7, sig)


if __name__ == "__main__":
    parser = argparse.ArgumentParser()
    parser.add_argument("--lab", help="pointmark-lab binary, to make the record seeds")
    parser.add_argument("corpus", nargs="?", default=ROOT)
    args = parser.parse_args()
    ROOT = args.corpus
    if args.lab:
        record_seeds(args.lab)
    ply_seeds()
    pcd_seeds()
    xyz_seeds()
    correspondence_seeds()
    bearer_seeds()
