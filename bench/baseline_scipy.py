#!/usr/bin/env python3
"""The comparison baseline of docs/performance.md: the same embed and verify
as pointmark (docs/method.md), written the way a competent NumPy/SciPy user
would in an afternoon: cKDTree, scipy.sparse, ARPACK's shift-invert `eigsh`,
vectorised MLS. One process does one thing, as the lab CLI does.

  baseline_scipy.py embed  --in CLOUD.ply --out MARKED.ply --basis BASIS.npz
  baseline_scipy.py verify --original CLOUD.ply --basis BASIS.npz --suspect S.ply
  baseline_scipy.py compare --basis BASIS.npz --record LAB.rec

`compare` reads a pointmark-lab record (docs/record-format.md) and checks that
both made the same patches, the same m per patch and the same eigenvalues
(largest difference <= 1e-8), the agreement the benchmark requires before it
prints a ratio. Exit 0 when they agree, 1 when not, 2 for bad input.

Parameters are pointmark's defaults: w = 56 bits, chip rate c = 3, u = 10,
k = 8 neighbours, alpha = 0.0018 of the bounding-box diagonal, patches of
[S, 2S) points with S = u c w, the graph's null space skipped, shift -0.01.
The bits and signs come from SHA-256 of the key rather than pointmark's exact
derivation: they cost nothing next to the spectra and do not change the work.
"""
import argparse
import hashlib
import struct
import sys

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.sparse.linalg import eigsh
from scipy.spatial import cKDTree
from scipy.stats import norm

BITS, CHIP_RATE, FREQ_USAGE, NEIGHBORS = 56, 3, 10, 8
STRENGTH = 0.0018
SHIFT = -0.01
PATCH_SIZE = FREQ_USAGE * CHIP_RATE * BITS


# ---- I/O: binary or ASCII PLY with float or double x, y, z -----------------

PLY_TYPES = {"char": "i1", "uchar": "u1", "short": "i2", "ushort": "u2", "int": "i4",
             "uint": "u4", "float": "f4", "double": "f8", "int8": "i1", "uint8": "u1",
             "int16": "i2", "uint16": "u2", "int32": "i4", "uint32": "u4",
             "float32": "f4", "float64": "f8"}


def read_ply(path):
    with open(path, "rb") as f:
        if f.readline().strip() != b"ply":
            raise ValueError(f"{path}: not a PLY file")
        fmt, count, props = None, None, []
        in_vertex = False
        while True:
            line = f.readline()
            if not line:
                raise ValueError(f"{path}: header has no end_header")
            words = line.decode("ascii").split()
            if not words:
                continue
            if words[0] == "format":
                fmt = words[1]
            elif words[0] == "element":
                in_vertex = words[1] == "vertex"
                if in_vertex:
                    count = int(words[2])
            elif words[0] == "property" and in_vertex:
                if words[1] == "list":
                    raise ValueError(f"{path}: list properties on vertices are not supported")
                props.append((words[2], PLY_TYPES[words[1]]))
            elif words[0] == "end_header":
                break
        if fmt == "ascii":
            data = np.loadtxt(f, max_rows=count, ndmin=2)
            names = [p[0] for p in props]
            return np.column_stack([data[:, names.index(a)] for a in "xyz"]).astype(np.float64)
        order = "<" if fmt == "binary_little_endian" else ">"
        dtype = np.dtype([(name, order + t) for name, t in props])
        data = np.frombuffer(f.read(dtype.itemsize * count), dtype=dtype, count=count)
        return np.column_stack([data[a].astype(np.float64) for a in "xyz"])


def write_ply(path, points):
    header = ("ply\nformat binary_little_endian 1.0\nelement vertex %d\n"
              "property float x\nproperty float y\nproperty float z\nend_header\n" % len(points))
    with open(path, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(points.astype("<f4").tobytes())


def diagonal(points):
    return float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))


# ---- embedding --------------------------------------------------------------

def principal_axis(points):
    centered = points - points.mean(axis=0)
    _, vectors = np.linalg.eigh(centered.T @ centered)
    axis = vectors[:, -1]
    return -axis if axis[np.argmax(np.abs(axis))] < 0 else axis  # pointmark's sign rule


def build_patches(points, target=PATCH_SIZE):
    """Median splits along the principal axis while a set has >= 2S points;
    ties broken by point index (as pointmark does)."""
    done, todo = [], [np.arange(len(points))]
    while todo:
        idx = todo.pop()
        if len(idx) < 2 * target:
            done.append(np.sort(idx))
            continue
        key = points[idx] @ principal_axis(points[idx])
        order = np.lexsort((idx, key))
        half = len(idx) // 2
        todo.append(idx[order[half:]])
        todo.append(idx[order[:half]])
    return done


def knn_laplacian(points, k=NEIGHBORS):
    n = len(points)
    _, nbr = cKDTree(points).query(points, k + 1)
    rows = np.repeat(np.arange(n), k + 1)
    cols = nbr.ravel()
    keep = rows != cols
    adjacency = sp.coo_matrix((np.ones(keep.sum()), (rows[keep], cols[keep])), shape=(n, n))
    adjacency = ((adjacency + adjacency.T) > 0).astype(np.float64)
    degree = np.asarray(adjacency.sum(axis=1)).ravel()
    return (sp.diags(degree) - adjacency).tocsc()


def patch_basis(points):
    """The m = a / u eigenvectors of the kNN Laplacian above its null space."""
    laplacian = knn_laplacian(points)
    m = len(points) // FREQ_USAGE
    components, _ = connected_components(laplacian, directed=False)
    values, vectors = eigsh(laplacian, k=m + components, sigma=SHIFT, which="LM")
    order = np.argsort(values)
    return values[order][components:], vectors[:, order][:, components:].astype(np.float32)


def chip_signs(key, patch, m):
    """Chip values (bit i of H, repeated c times) times keyed signs: +-1 per chip."""
    digest = hashlib.sha256(key.encode()).digest()
    bits = np.unpackbits(np.frombuffer(digest, dtype=np.uint8))[:BITS].astype(np.float64)
    chips = bits[np.arange(m) % BITS] * 2 - 1
    seed = int.from_bytes(hashlib.sha256(digest + struct.pack("<I", patch)).digest()[:8], "little")
    signs = np.random.default_rng(seed).choice([-1.0, 1.0], size=m)
    return chips * signs


def embed(args):
    points = read_ply(args.input)
    l = diagonal(points)
    marked = points.copy()
    patches = build_patches(points)
    saved = {"patch_count": len(patches)}
    for p, idx in enumerate(patches):
        values, vectors = patch_basis(points[idx])
        b = chip_signs(args.key, p, vectors.shape[1])
        v = vectors.astype(np.float64)
        z = v.T @ points[idx]                       # spectral coefficients, m x 3
        residual = points[idx] - v @ z
        modulated = z + (args.strength * l * b)[:, None]  # the same sign on x, y and z
        marked[idx] = residual + v @ modulated
        saved[f"idx{p}"], saved[f"values{p}"], saved[f"vectors{p}"] = idx, values, vectors
    write_ply(args.out, marked)
    np.savez(args.basis, **saved)


# ---- verification -------------------------------------------------------------

def median_spacing(tree, points):
    return float(np.median(tree.query(points, 2)[0][:, 1]))


def similarity_icp(suspect, tree, iterations=30, keep=0.9):
    """Trimmed point-to-point ICP with uniform scale (Umeyama), from the identity."""
    moved = suspect.copy()
    for _ in range(iterations):
        dist, nearest = tree.query(moved)
        inliers = dist <= np.quantile(dist, keep)
        src, dst = moved[inliers], tree.data[nearest[inliers]]
        ms, md = src.mean(axis=0), dst.mean(axis=0)
        u, s, vt = np.linalg.svd((dst - md).T @ (src - ms))
        d = np.diag([1, 1, np.sign(np.linalg.det(u @ vt))])
        rotation = u @ d @ vt
        scale = (s * np.diag(d)).sum() / ((src - ms) ** 2).sum()
        moved = scale * moved @ rotation.T + (md - scale * rotation @ ms)
        if np.abs(scale - 1) < 1e-9 and np.abs(rotation - np.eye(3)).max() < 1e-9:
            break
    return moved


def mls_project(queries, surface, tree, query_spacing):
    """Levin's two-step MLS projection of every query onto the surface:
    Gaussian-weighted plane, then a weighted quadratic height field."""
    surface_spacing = median_spacing(tree, surface)
    k = int(np.clip(round(16 * (query_spacing / surface_spacing) ** 2), 10, 40))
    dist, nbr = tree.query(queries, k)
    covered = dist[:, 0] <= max(3 * query_spacing, 2 * surface_spacing)
    x = surface[nbr]                                        # N x k x 3
    h = 0.5 * dist[:, -1:]
    w = np.exp(-(dist / h) ** 2)
    w /= w.sum(axis=1, keepdims=True)
    center = np.einsum("nk,nkd->nd", w, x)
    d = x - center[:, None, :]
    cov = np.einsum("nk,nki,nkj->nij", w, d, d)
    _, frames = np.linalg.eigh(cov)                          # columns: least variance first
    normal, e1, e2 = frames[:, :, 0], frames[:, :, 1], frames[:, :, 2]
    foot = queries - np.einsum("nd,nd->n", queries - center, normal)[:, None] * normal
    rel = x - foot[:, None, :]
    u = np.einsum("nkd,nd->nk", rel, e1)
    v = np.einsum("nkd,nd->nk", rel, e2)
    height = np.einsum("nkd,nd->nk", rel, normal)
    w2 = np.exp(-(np.linalg.norm(rel, axis=2) / h) ** 2)
    design = np.stack([np.ones_like(u), u, v, u * u, u * v, v * v], axis=2)
    gram = np.einsum("nk,nki,nkj->nij", w2, design, design) + 1e-12 * np.eye(6)
    rhs = np.einsum("nk,nki,nk->ni", w2, design, height)
    g0 = np.linalg.solve(gram, rhs[:, :, None])[:, 0, 0]
    projected = foot + g0[:, None] * normal
    return np.where(covered[:, None], projected, queries), covered


def verify(args):
    original = read_ply(args.original)
    suspect = read_ply(args.suspect)
    saved = np.load(args.basis)
    original_tree = cKDTree(original)
    spacing = median_spacing(original_tree, original)
    registered = similarity_icp(suspect, original_tree)
    suspect_tree = cKDTree(registered)
    projected, covered = mls_project(original, registered, suspect_tree, spacing)
    reference, _ = mls_project(original, original, original_tree, spacing)
    displacement = np.where(covered[:, None], projected - reference, 0.0).sum(axis=1)
    z_scores = []
    for p in range(int(saved["patch_count"])):
        idx, vectors = saved[f"idx{p}"], saved[f"vectors{p}"].astype(np.float64)
        if not covered[idx].any():
            continue
        s = vectors.T @ displacement[idx]
        b = chip_signs(args.key, p, len(s))
        scale = np.sqrt((s * s).sum())
        z_scores.append(float(b @ s / scale) if scale > 0 else 0.0)
    z = np.array(z_scores)
    if len(z) == 0:
        print("absent: no patch covered")
        return 1
    p_best = -np.expm1(len(z) * np.log1p(-norm.sf(z.max())))
    p_sum = norm.sf(z.sum() / np.sqrt(len(z)))
    p = min(1.0, 2 * min(p_best, p_sum))
    present = p <= 1e-6
    print(f"{'present' if present else 'absent'}: p = {p:.3g}, {len(z)} patches, "
          f"max z {z.max():.2f}")
    return 0 if present else 1


# ---- agreement with a pointmark-lab record ------------------------------------

def read_lab_record(path):
    """Patches and eigenvalues of a pointmark-lab record with bases."""
    blob = open(path, "rb").read()
    if blob[:8] != b"PMRECORD":
        raise ValueError(f"{path}: not a pointmark record")
    if hashlib.sha256(blob[:-32]).digest() != blob[-32:]:
        raise ValueError(f"{path}: checksum mismatch")
    version, flags = struct.unpack_from("<II", blob, 8)
    if not flags & 1:
        raise ValueError(f"{path}: record has no bases (embed with the lab's --record)")
    offset = 16 + 3 * 4 + 8 + 2 * 4 + 1 + 2 + 8 + (16 if version >= 2 else 0)
    offset += (3 + 3 + 9 + 1) * 8 + 8 + 2 * 32
    (count,) = struct.unpack_from("<I", blob, offset)
    offset += 4
    patches = []
    for _ in range(count):
        (size,) = struct.unpack_from("<I", blob, offset)
        patches.append(np.frombuffer(blob, "<i4", size, offset + 4))
        offset += 4 + 4 * size
    values = []
    for _ in range(count):
        rows, cols, _null = struct.unpack_from("<III", blob, offset)
        offset += 12
        values.append(np.frombuffer(blob, "<f8", cols, offset))
        offset += 8 * cols + 4 * rows * cols
    return patches, values


def compare(args):
    saved = np.load(args.basis)
    ours = {tuple(saved[f"idx{p}"]): saved[f"values{p}"] for p in range(int(saved["patch_count"]))}
    patches, values = read_lab_record(args.record)
    worst, problems = 0.0, []
    for p, (idx, lab_values) in enumerate(zip(patches, values)):
        mine = ours.get(tuple(idx))
        if mine is None:
            problems.append(f"lab patch {p} ({len(idx)} points) is not a baseline patch")
            continue
        if len(mine) != len(lab_values):
            problems.append(f"patch {p}: m = {len(lab_values)} (lab) vs {len(mine)} (baseline)")
            continue
        worst = max(worst, float(np.abs(mine - lab_values).max()))
    if len(patches) != len(ours):
        problems.append(f"{len(patches)} patches (lab) vs {len(ours)} (baseline)")
    agree = not problems and worst <= 1e-8
    print(f"{'agree' if agree else 'DISAGREE'}: {len(patches)} patches, "
          f"m = {sum(len(v) for v in values)} in all, largest eigenvalue difference {worst:.2e}")
    for line in problems:
        print("  " + line)
    return 0 if agree else 1


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    e = sub.add_parser("embed")
    e.add_argument("--in", dest="input", required=True)
    e.add_argument("--out", required=True)
    e.add_argument("--basis", required=True)
    e.add_argument("--key", default="baseline key")
    e.add_argument("--strength", type=float, default=STRENGTH)
    v = sub.add_parser("verify")
    v.add_argument("--original", required=True)
    v.add_argument("--basis", required=True)
    v.add_argument("--suspect", required=True)
    v.add_argument("--key", default="baseline key")
    c = sub.add_parser("compare")
    c.add_argument("--basis", required=True)
    c.add_argument("--record", required=True)
    args = parser.parse_args()
    try:
        if args.command == "embed":
            return embed(args) or 0
        if args.command == "verify":
            return verify(args)
        return compare(args)
    except (OSError, ValueError, KeyError) as error:
        print(f"baseline_scipy: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
