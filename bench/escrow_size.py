#!/usr/bin/env python3
"""Escrow size per asset and what compressing the eigenvector cache would give.

  escrow_size.py dbsize DATA_DIR                 logical database size in bytes
  escrow_size.py sizes DATA_DIR ASSET_ID...      Markdown: bytes per point by kind
  escrow_size.py compress DATA_DIR ASSET_ID      Markdown: zlib on the cache blobs

Reads the escrow read-only (docs/storage.md): an asset row names its original,
marked and record blobs by SHA-256; asset_patch_cache names one eigenvector
cache blob per patch; a blob lives at blobs/<hh>/<62 hex>. The database part
of an asset is the payload of its rows (assets, asset_patch_cache, its audit
entries), as SQLite's length() counts it; page overhead is in the dbsize delta.
Nothing is written: the storage format is not changed, only measured.
"""
import hashlib
import os
import sqlite3
import sys
import time
import zlib


def connect(data_dir):
    db = os.path.join(data_dir, "escrow.db")
    return sqlite3.connect(f"file:{db}?mode=ro", uri=True)


def blob_path(data_dir, digest):
    return os.path.join(data_dir, "blobs", digest[:2], digest[2:])


def blob_size(data_dir, digest):
    return os.stat(blob_path(data_dir, digest)).st_size


def db_size(data_dir):
    con = connect(data_dir)
    (pages,) = con.execute("PRAGMA page_count").fetchone()
    (page_size,) = con.execute("PRAGMA page_size").fetchone()
    con.close()
    return pages * page_size


def row_bytes(con, table, where, args):
    cols = [r[1] for r in con.execute(f"PRAGMA table_info({table})")]
    total = " + ".join(f"coalesce(length({c}), 0)" for c in cols)
    (n,) = con.execute(f"SELECT coalesce(sum({total}), 0) FROM {table} WHERE {where}", args).fetchone()
    return n


def asset_parts(data_dir, asset_id):
    con = connect(data_dir)
    row = con.execute(
        "SELECT name, point_count, original_blob, marked_blob, record_blob FROM assets WHERE id = ?",
        (asset_id,),
    ).fetchone()
    if row is None:
        sys.exit(f"escrow_size.py: no asset {asset_id} in {data_dir}")
    name, points, original, marked, record = row
    cache = [h for (h,) in con.execute(
        "SELECT blob_hash FROM asset_patch_cache WHERE asset_id = ? ORDER BY patch_index", (asset_id,))]
    rows = (row_bytes(con, "assets", "id = ?", (asset_id,))
            + row_bytes(con, "asset_patch_cache", "asset_id = ?", (asset_id,))
            + row_bytes(con, "audit_log", "object = ?", (asset_id,)))
    con.close()
    return {
        "name": name, "points": points, "patches": len(cache), "cache_hashes": cache,
        "original": blob_size(data_dir, original), "marked": blob_size(data_dir, marked),
        "record": blob_size(data_dir, record),
        "cache": sum(blob_size(data_dir, h) for h in cache), "rows": rows,
    }


def cmd_sizes(data_dir, assets):
    kinds = ["original", "marked", "record", "cache", "rows"]
    print("| asset | points | patches | original | marked | record (no eigenvectors) "
          "| eigenvector cache | DB rows | total |")
    print("|---|---|---|---|---|---|---|---|---|")
    for asset_id in assets:
        p = asset_parts(data_dir, asset_id)
        n = p["points"]
        cells = [f"{p[k] / n:.1f} B/pt ({p[k] / 1e6:.2f} MB)" if p[k] >= 1e5 else
                 f"{p[k] / n:.2f} B/pt ({p[k]} B)" for k in kinds]
        total = sum(p[k] for k in kinds)
        print(f"| {p['name']} | {n} | {p['patches']} | " + " | ".join(cells)
              + f" | {total / n:.1f} B/pt ({total / 1e6:.2f} MB) |")


def best_of(times, f):
    best = None
    for _ in range(times):
        t0 = time.perf_counter()
        out = f()
        dt = time.perf_counter() - t0
        best = dt if best is None or dt < best else best
    return best, out


def shuffle4(b):
    return b"".join(b[i::4] for i in range(4))


def unshuffle4(s, n):
    out = bytearray(n)
    off = 0
    for i in range(4):
        count = len(range(i, n, 4))
        out[i::4] = s[off:off + count]
        off += count
    return bytes(out)


def cmd_compress(data_dir, asset_id):
    p = asset_parts(data_dir, asset_id)
    blobs = []
    for h in p["cache_hashes"]:
        with open(blob_path(data_dir, h), "rb") as f:
            blobs.append(f.read())
    raw = sum(len(b) for b in blobs)
    # What every Verify already pays per cached blob: its SHA-256 check on read.
    sha_s, _ = best_of(3, lambda: [hashlib.sha256(b).digest() for b in blobs])
    print(f"Eigenvector cache of {p['name']}: {p['patches']} blobs, {raw / 1e6:.2f} MB "
          f"({raw / p['points']:.0f} B/pt); SHA-256 of all of them (done on every Verify): "
          f"{sha_s * 1e3:.0f} ms.")
    print()
    print("| variant | compressed MB | ratio | B/pt | compress s (all blobs) "
          "| decompress ms (all blobs = one Verify, 1 thread) |")
    print("|---|---|---|---|---|---|")
    variants = [
        ("zlib level 1", lambda b: zlib.compress(b, 1), lambda c, n: zlib.decompress(c)),
        ("zlib level 6", lambda b: zlib.compress(b, 6), lambda c, n: zlib.decompress(c)),
        ("byte-shuffle (4) + zlib level 1", lambda b: zlib.compress(shuffle4(b), 1),
         lambda c, n: unshuffle4(zlib.decompress(c), n)),
        ("byte-shuffle (4) + zlib level 6", lambda b: zlib.compress(shuffle4(b), 6),
         lambda c, n: unshuffle4(zlib.decompress(c), n)),
    ]
    for name, comp, decomp in variants:
        comp_s, packed = best_of(1, lambda: [comp(b) for b in blobs])
        dec_s, restored = best_of(3, lambda: [decomp(c, len(b)) for c, b in zip(packed, blobs)])
        if restored != blobs:
            sys.exit(f"escrow_size.py: {name} did not round-trip")
        size = sum(len(c) for c in packed)
        print(f"| {name} | {size / 1e6:.2f} | {raw / size:.2f} | {size / p['points']:.0f} "
              f"| {comp_s:.2f} | {dec_s * 1e3:.0f} |")


def main(argv):
    if len(argv) >= 3 and argv[1] == "dbsize":
        print(db_size(argv[2]))
    elif len(argv) >= 4 and argv[1] == "sizes":
        cmd_sizes(argv[2], argv[3:])
    elif len(argv) == 4 and argv[1] == "compress":
        cmd_compress(argv[2], argv[3])
    else:
        sys.exit(__doc__)


if __name__ == "__main__":
    main(sys.argv)
