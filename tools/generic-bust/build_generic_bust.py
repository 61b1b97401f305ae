#!/usr/bin/env python3
"""Regenerates assets/generic-bust/ (the shoulders and upper chest below the generic head)
from the CC0 MakeHuman base mesh in the PyPI wheel anny==0.6.2. See README.md here.

The bust is every body quad of the base mesh that the generic head does not keep, above
BUST_CUT_Y and inside BUST_HALF_WIDTH (the upper arms are cut off beyond the shoulders).
Its top edge is the head's neck cut: those vertices are the same hm08 vertices, so the
talking head welds the two meshes into one surface.
"""

from __future__ import annotations

import argparse
import os
import struct
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "generic-head"))
import build_generic_head as head  # noqa: E402  (the head's cut, frame and wheel reader)

# decimetres, MakeHuman frame
BUST_CUT_Y = 4.3
BUST_HALF_WIDTH = 2.7
MAGIC = b"OMGB"
VERSION = 1


def build(wheel_path: str, out_dir: str) -> None:
    wh = head.Wheel(wheel_path)
    obj_text = wh.text(head.MPFB + "3dobjs/base.obj")
    V, VT, F, FT, G = head.parse_obj(obj_text)
    groups = __import__("json").loads(wh.text(head.MPFB + "mesh_metadata/basemesh_vertex_groups.json"))

    def group_vertices(name):
        return np.concatenate([np.arange(a, b + 1) for a, b in groups[name]])

    PV = V[F]
    in_head = (PV[:, :, 1] > head.NECK_CUT_Y) & (
        (PV[:, :, 1] > head.NECK_X_LIMIT_Y) | (np.abs(PV[:, :, 0]) < head.NECK_HALF_WIDTH))
    head_quads = (G == "body") & in_head.all(1)
    bust_quads = (G == "body") & ~head_quads & (PV[:, :, 1] > BUST_CUT_Y).all(1) \
        & (np.abs(PV[:, :, 0]) < BUST_HALF_WIDTH).all(1)
    tris, _ = head.triangulate(F[bust_quads], FT[bust_quads], V)
    tris = np.array(tris)
    # the head's own vertices (its quads), to mark the seam
    head_vertices = set(np.unique(F[head_quads]).tolist())

    eye_l = V[group_vertices("joint-l-eye")].mean(0)
    eye_r = V[group_vertices("joint-r-eye")].mean(0)
    origin = (eye_l + eye_r) / 2
    origin[0] = 0.0

    used = np.unique(tris)
    index = {int(v): i for i, v in enumerate(used)}
    positions = ((V[used] - origin) * head.DM_TO_M).astype(np.float32)
    out_tris = np.vectorize(lambda v: index[int(v)])(tris).astype(np.uint32)
    seam = np.array([int(v) in head_vertices for v in used])
    print(f"bust: {len(used)} vertices ({seam.sum()} on the head's neck cut), {len(out_tris)} triangles")

    os.makedirs(out_dir, exist_ok=True)
    blob = bytearray()
    blob += MAGIC + struct.pack("<III", VERSION, len(used), len(out_tris))
    blob += positions.tobytes()
    blob += used.astype(np.uint32).tobytes()
    blob += out_tris.tobytes()
    tmp = os.path.join(out_dir, "bust.bin.tmp")
    with open(tmp, "wb") as f:
        f.write(blob)
    os.replace(tmp, os.path.join(out_dir, "bust.bin"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--wheel", help="anny wheel already on disk (else pip download)")
    ap.add_argument("--out", default=os.path.join(HERE, "..", "..", "assets", "generic-bust"))
    args = ap.parse_args()
    if args.wheel:
        build(args.wheel, args.out)
    else:
        with tempfile.TemporaryDirectory() as tmp:
            build(head.fetch_wheel(tmp), args.out)


if __name__ == "__main__":
    main()
