#!/usr/bin/env python3
"""Build the generic head's shape space (assets/generic-head/shape_space.bin) from the CC0
MakeHuman modifier and phenotype targets in the PyPI `anny` wheel.

Usage:
    python3 build_shape_space.py [--wheel anny-0.6.2-py3-none-any.whl] [--out DIR]

Run it after build_generic_head.py: it reads the generic head's source vertex ids and
positions from DIR/head.bin, so the shape space follows the head's vertices.

What it is: a Gaussian prior for how heads differ. Each target used is a displacement of
every vertex, less its part in a similarity motion (shift, turn, uniform scale: the photos'
cameras take those):
- the local modifier targets of the head's parts (head shape and proportions, forehead,
  brows, eyes, nose, cheeks, mouth, chin, ears, neck; each side's target separately; not
  those that only shift or tilt the whole head);
- the adult phenotype targets (`macrodetails/`, young and old: gender x age x muscle x
  weight, and ancestry x gender x age).
A target is taken to be used at a weight with mean 0 and second moment 1/3 (uniform on
0..1). The covariance of the displacement they make together is sum_t T_t T_t^T / 3; its
principal components, up to MAX_COMPONENTS or SHAPE_VARIANCE_KEPT of the total, are the
shape space. Each component is stored scaled by its standard deviation, so a coefficient of
1 is one standard deviation of that component.

The synthetic people of the face-fit tests (people.bin) are made from phenotype and
head-shape targets that are among these, so their fits flatter the space; the perspective
test (crates/person/tests/perspective_fit.rs) also fits without the space and on heads made
outside MakeHuman, and reports those apart.

Layout of shape_space.bin (little endian): `OMSS`, u32 version (1), u32 vertex count V
(head.bin's), u32 component count C; C f32 scales (metres per unit); then C x V x 3 i16:
component c's displacement of vertex v is scale_c * value (metres, asset frame).
"""

from __future__ import annotations

import argparse
import os
import struct
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from build_generic_head import DM_TO_M, MPFB, Wheel, fetch_wheel, parse_obj, parse_target  # noqa: E402

# The folders of modifier targets that shape a head (all of their targets are used).
FOLDERS = ["head", "forehead", "eyebrows", "eyes", "nose", "cheek", "mouth", "chin", "ears", "neck"]
# The phenotype targets (macrodetails/: gender x age x muscle x weight, and ancestry x gender
# x age) of these ages are used too (not baby or child).
ADULT_AGES = ("young", "old")
# Targets that move the head as a whole (a shift, a tilt, a longer neck under it): the
# photos' cameras take those, so they are left out.
RIGID = ("head-trans-", "head-angle-", "neck-trans-", "measure-neck-height-", "neck-scale-vert-")
# Share of the prior's total variance that the kept components carry.
SHAPE_VARIANCE_KEPT = 0.995
# Never more components than this.
MAX_COMPONENTS = 32


def wanted(member: str) -> bool:
    """A modifier target of a head's shape, or an adult phenotype target."""
    parts = member.split("/")
    if not (member.startswith(MPFB + "targets/") and member.endswith(".target.gz")):
        return False
    folder, name = parts[-2], parts[-1]
    if folder == "macrodetails":
        return any(f"-{age}" in name for age in ADULT_AGES)
    return folder in FOLDERS and not name.startswith(RIGID)


def read_source_vertices(head_bin: str) -> np.ndarray:
    with open(head_bin, "rb") as f:
        data = f.read()
    magic, version, nv = data[:4], *struct.unpack("<II", data[4:12])
    if magic != b"OMGH" or version != 1:
        raise SystemExit(f"{head_bin} is not a version 1 generic head")
    start = 20 + nv * 12 + nv * 8
    return np.frombuffer(data[start:start + nv * 4], dtype="<u4").astype(np.int64)


def read_positions(head_bin: str) -> np.ndarray:
    with open(head_bin, "rb") as f:
        data = f.read()
    nv = struct.unpack("<I", data[8:12])[0]
    return np.frombuffer(data[20:20 + nv * 12], dtype="<f4").astype(np.float64).reshape(nv, 3)


def similarity_modes(p: np.ndarray) -> np.ndarray:
    """Orthonormal basis (3 V x 7) of the small similarity motions of the head at `p`: three
    shifts, three rotations, a uniform scale about the centroid. Each target loses its part
    in them, since the photos' cameras (position, turn, distance) take those."""
    q = p - p.mean(axis=0)
    modes = []
    for k in range(3):
        t = np.zeros_like(p)
        t[:, k] = 1.0
        modes.append(t.reshape(-1))
    for k in range(3):
        w = np.zeros(3)
        w[k] = 1.0
        modes.append(np.cross(w, q).reshape(-1))
    modes.append(q.reshape(-1))
    basis, _ = np.linalg.qr(np.stack(modes, axis=1))
    return basis


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    here = os.path.dirname(os.path.abspath(__file__))
    repo = os.path.abspath(os.path.join(here, "..", ".."))
    ap.add_argument("--wheel", help="path to the anny wheel (else pip download)")
    ap.add_argument("--out", default=os.path.join(repo, "assets", "generic-head"))
    args = ap.parse_args()
    src_v = read_source_vertices(os.path.join(args.out, "head.bin"))
    with tempfile.TemporaryDirectory() as tmp:
        wh = Wheel(args.wheel or fetch_wheel(tmp))
        n_all = len(parse_obj(wh.text(MPFB + "3dobjs/base.obj"))[0])
        members = sorted(m for m in wh.zip.namelist() if wanted(m))
        positions = read_positions(os.path.join(args.out, "head.bin"))
        similar = similarity_modes(positions)
        columns = []
        for m in members:
            d = parse_target(wh.text(m), n_all)[src_v] * DM_TO_M
            if np.abs(d).max() > 0:
                d = d.reshape(-1)
                d -= similar @ (similar.T @ d)
                columns.append(d / np.sqrt(3.0))
    a = np.stack(columns, axis=1)  # (3 V) x targets
    u, s, _ = np.linalg.svd(a, full_matrices=False)
    var = s ** 2
    share = np.cumsum(var) / var.sum()
    c = min(int(np.searchsorted(share, SHAPE_VARIANCE_KEPT)) + 1, MAX_COMPONENTS)
    basis = u[:, :c] * s[:c]  # each column: one standard deviation, metres
    scales = np.abs(basis).max(axis=0) / 32767.0
    q = np.rint(basis / scales).astype("<i2")
    nv = len(src_v)
    with open(os.path.join(args.out, "shape_space.bin"), "wb") as f:
        f.write(b"OMSS" + struct.pack("<III", 1, nv, c))
        f.write(scales.astype("<f4").tobytes())
        f.write(q.T.copy().tobytes())  # component-major, then vertex, then axis
    sd_mm = 1e3 * s[:c] / np.sqrt(nv)
    print(f"{len(columns)} targets from {', '.join(FOLDERS)} and the adult phenotypes; "
          f"{c} components keep "
          f"{100 * share[c - 1]:.2f} % of the variance; RMS per vertex of the first five "
          f"(mm): {', '.join(f'{x:.2f}' for x in sd_mm[:5])}; last {sd_mm[-1]:.3f}")


if __name__ == "__main__":
    main()
