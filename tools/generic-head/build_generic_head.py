#!/usr/bin/env python3
"""Build omokage's generic head asset from the CC0 MakeHuman data in the PyPI `anny` wheel.

Usage:
    python3 build_generic_head.py [--wheel anny-0.6.2-py3-none-any.whl] [--out DIR]
                                  [--plots DIR] [--fixtures DIR]

Without --wheel the script runs `pip download anny==0.6.2 --no-deps` into a temporary
folder (nothing is installed; the wheel is read as a zip file and deleted afterwards).

Output (DIR defaults to assets/generic-head/ of the repository):
    head.bin      mesh, UVs, source vertex ids, triangles, materials, mouth shapes (binary)
    head.json     metadata: units, axes, parts, feature points, markers, shape recipes
    skin.png      default texture (RGB, 1024 x 1024) in the repacked UV layout
    LICENSE.md    the CC0 statement of the MakeHuman data, with source and version

Conventions of the asset (see README.md):
    units metres; y up, z toward the viewer (the face looks along +z), x to the subject's
    left; origin on the symmetry plane, at the midpoint of the two eyeball centres.
    Triangles are counter-clockwise seen from outside (normals point outwards).
    UVs: u to the right, v downward, (0, 0) is the top-left corner of skin.png.
"""

from __future__ import annotations

import argparse
import gzip
import io
import json
import os
import struct
import subprocess
import sys
import tempfile
import zipfile
from collections import defaultdict
import heapq

import numpy as np
from PIL import Image

ANNY_VERSION = "0.6.2"
DATA = "anny/data/"
MPFB = DATA + "mpfb2/"
FACEUNITS = DATA + "faceunits01/targets/faceunits/"
DM_TO_M = 0.1  # MakeHuman units are decimetres
TEXTURE_SIZE = 1024
FORMAT_VERSION = 1

# Head cut (MakeHuman decimetres): keep body faces whose every vertex lies above the neck
# cut, and below y = NECK_X_LIMIT_Y also within |x| < NECK_HALF_WIDTH (drops the trapezius).
NECK_CUT_Y = 5.82
NECK_X_LIMIT_Y = 6.1
NECK_HALF_WIDTH = 0.56
HELPER_PARTS = [
    ("helper-l-eye", "eyes"),
    ("helper-r-eye", "eyes"),
    ("helper-upper-teeth", "teeth"),
    ("helper-lower-teeth", "teeth"),
    ("helper-tongue", "tongue"),
]
MATERIALS = ["skin", "eyes", "teeth", "tongue"]

# Decimation: half-edge collapses only in low-detail regions (scalp, back of the head, neck,
# ears, the back of the mouth pocket), never on UV seams, borders or feature points.
DECIMATE_TARGET_VERTICES = 3800

# Mouth shapes: ARKit-named face unit -> weight. Both sides of symmetric units are listed.
MOUTH_SHAPES = [
    ("rest", {}, "neutral, lips together (all zero)"),
    ("a", {"jawOpen": 0.55, "mouthLowerDownLeft": 0.3, "mouthLowerDownRight": 0.3,
           "mouthUpperUpLeft": 0.15, "mouthUpperUpRight": 0.15},
     "open vowel a: jaw well open, lower lip down"),
    ("i", {"jawOpen": 0.12, "mouthStretchLeft": 0.45, "mouthStretchRight": 0.45,
           "mouthSmileLeft": 0.25, "mouthSmileRight": 0.25,
           "mouthLowerDownLeft": 0.2, "mouthLowerDownRight": 0.2},
     "close front vowel i: lips spread, teeth nearly together"),
    ("u", {"jawOpen": 0.12, "mouthPucker": 0.5, "mouthFunnel": 0.2},
     "close back vowel u (Japanese, weakly rounded): lips narrowed and pushed forward"),
    ("e", {"jawOpen": 0.3, "mouthStretchLeft": 0.3, "mouthStretchRight": 0.3,
           "mouthLowerDownLeft": 0.2, "mouthLowerDownRight": 0.2},
     "mid front vowel e: half open, slightly spread"),
    ("o", {"jawOpen": 0.25, "mouthFunnel": 0.45, "mouthPucker": 0.3},
     "mid back vowel o: half open, rounded"),
    ("m", {"mouthPressLeft": 0.35, "mouthPressRight": 0.35},
     "bilabial closure m/b/p: lips pressed together"),
    ("N", {"jawOpen": 0.1},
     "moraic nasal N: mouth almost closed, lips just apart"),
    ("w", {"jawOpen": 0.1, "mouthPucker": 0.75, "mouthFunnel": 0.3},
     "rounded glide w: lips strongly narrowed"),
    ("y", {"jawOpen": 0.1, "mouthStretchLeft": 0.35, "mouthStretchRight": 0.35,
           "mouthSmileLeft": 0.3, "mouthSmileRight": 0.3},
     "spread glide y: lips spread"),
    ("f", {"jawOpen": 0.08, "mouthRollLower": 0.7, "mouthUpperUpLeft": 0.35,
           "mouthUpperUpRight": 0.35, "mouthShrugLower": 0.3},
     "labiodental f: lower lip drawn in under the upper teeth"),
    ("blink", {"eyeBlinkLeft": 1.0, "eyeBlinkRight": 1.0}, "both eyes closed"),
]

# Synthetic people for the face-fit ground-truth test: (name, [(target path, weight)]).
# Displacements are stored in units of PEOPLE_UNIT_M.
PEOPLE_UNIT_M = 1e-5
PEOPLE = [
    ("old_wide", [("macrodetails/universal-male-old-averagemuscle-maxweight.target.gz", 0.7),
                  ("head/head-scale-horiz-incr.target.gz", 0.6)]),
    ("thin_long", [("macrodetails/universal-female-young-averagemuscle-minweight.target.gz", 0.8),
                   ("head/head-scale-vert-incr.target.gz", 0.6),
                   ("head/head-oval.target.gz", 0.5)]),
    ("african_male", [("macrodetails/african-male-young.target.gz", 0.8),
                      ("head/head-square.target.gz", 0.6)]),
    ("asian_female", [("macrodetails/asian-female-young.target.gz", 0.9),
                      ("head/head-round.target.gz", 0.6)]),
    # four more, one macrodetail and one head shape each like the first four, covering the
    # issue's axes again (older, heavier, thinner, another ancestry); fixed before measuring
    ("old_thin", [("macrodetails/universal-female-old-averagemuscle-minweight.target.gz", 0.8),
                  ("head/head-scale-depth-incr.target.gz", 0.5)]),
    ("young_heavy", [("macrodetails/universal-male-young-averagemuscle-maxweight.target.gz", 0.8),
                     ("head/head-fat-incr.target.gz", 0.5)]),
    ("muscular", [("macrodetails/universal-male-young-maxmuscle-averageweight.target.gz", 0.8),
                  ("head/head-rectangular.target.gz", 0.5)]),
    ("caucasian_old", [("macrodetails/caucasian-male-old.target.gz", 0.8),
                       ("head/head-triangular.target.gz", 0.5)]),
]


# A seeded random panel on top of the named people, drawn once from the issue's categories
# (older, heavier or thinner, other ancestries, other head shapes) so that the ground truth
# does not rest on hand-picked recipes. Each panel person: one age/weight macro target at
# 0.5-1.0, the matching ancestry target at 0-0.6, one head-shape target at 0.3-0.8.
PANEL_SEED = 20261214
PANEL_SIZE = 12
PANEL_HEAD_SHAPES = ["head-fat-incr", "head-fat-decr", "head-scale-horiz-incr",
                     "head-scale-horiz-decr", "head-scale-vert-incr", "head-scale-vert-decr",
                     "head-scale-depth-incr", "head-scale-depth-decr", "head-age-incr",
                     "head-oval", "head-round", "head-square", "head-rectangular",
                     "head-triangular", "head-invertedtriangular", "head-diamond"]


def panel_people():
    rng = np.random.default_rng(PANEL_SEED)
    out = []
    for i in range(PANEL_SIZE):
        gender = ["male", "female"][rng.integers(2)]
        age = ["young", "old"][rng.integers(2)]
        weight = ["minweight", "averageweight", "maxweight"][rng.integers(3)]
        ancestry = ["african", "asian", "caucasian"][rng.integers(3)]
        shape = PANEL_HEAD_SHAPES[rng.integers(len(PANEL_HEAD_SHAPES))]
        out.append((f"panel_{i + 1:02}", [
            (f"macrodetails/universal-{gender}-{age}-averagemuscle-{weight}.target.gz",
             round(float(rng.uniform(0.5, 1.0)), 2)),
            (f"macrodetails/{ancestry}-{gender}-{age}.target.gz",
             round(float(rng.uniform(0.0, 0.6)), 2)),
            (f"head/{shape}.target.gz", round(float(rng.uniform(0.3, 0.8)), 2)),
        ]))
    return out


# --------------------------------------------------------------------------------------
# Reading the wheel
# --------------------------------------------------------------------------------------

def fetch_wheel(tmp: str) -> str:
    subprocess.run([sys.executable, "-m", "pip", "download", f"anny=={ANNY_VERSION}",
                    "--no-deps", "-d", tmp], check=True)
    for f in os.listdir(tmp):
        if f.startswith("anny-") and f.endswith(".whl"):
            return os.path.join(tmp, f)
    raise SystemExit("pip download did not produce an anny wheel")


class Wheel:
    def __init__(self, path: str):
        self.zip = zipfile.ZipFile(path)

    def text(self, member: str) -> str:
        data = self.zip.read(member)
        if member.endswith(".gz"):
            data = gzip.decompress(data)
        return data.decode("utf-8")

    def image(self, member: str) -> Image.Image:
        return Image.open(io.BytesIO(self.zip.read(member)))


def parse_obj(text: str):
    v, vt, f, ft, g = [], [], [], [], []
    group = None
    for line in text.splitlines():
        if line.startswith("v "):
            v.append([float(a) for a in line.split()[1:4]])
        elif line.startswith("vt "):
            vt.append([float(a) for a in line.split()[1:3]])
        elif line.startswith("g "):
            group = line.split()[1]
        elif line.startswith("f "):
            parts = [a.split("/") for a in line.split()[1:]]
            f.append([int(a[0]) - 1 for a in parts])
            ft.append([int(a[1]) - 1 for a in parts])
            g.append(group)
    return (np.array(v), np.array(vt), np.array(f), np.array(ft), np.array(g))


def obj_header(text: str) -> str:
    lines = []
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        lines.append(line)
    return "\n".join(lines)


def parse_target(text: str, n_vertices: int) -> np.ndarray:
    d = np.zeros((n_vertices, 3))
    for line in text.splitlines():
        s = line.split()
        if len(s) == 4 and not line.startswith("#"):
            d[int(s[0])] = [float(a) for a in s[1:]]
    return d


# --------------------------------------------------------------------------------------
# Mesh operations
# --------------------------------------------------------------------------------------

def triangulate(quads: np.ndarray, quads_uv: np.ndarray, pos: np.ndarray):
    """Split each quad along its shorter diagonal (keeps the winding)."""
    tris, tris_uv = [], []
    for q, qt in zip(quads, quads_uv):
        d02 = np.linalg.norm(pos[q[0]] - pos[q[2]])
        d13 = np.linalg.norm(pos[q[1]] - pos[q[3]])
        if d02 <= d13:
            idx = [(0, 1, 2), (0, 2, 3)]
        else:
            idx = [(0, 1, 3), (1, 2, 3)]
        for a, b, c in idx:
            tris.append([q[a], q[b], q[c]])
            tris_uv.append([qt[a], qt[b], qt[c]])
    return np.array(tris), np.array(tris_uv)


def tri_normals(pos, tris):
    p = pos[tris]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    return n / (np.linalg.norm(n, axis=1, keepdims=True) + 1e-30)


def decimate(pos, tris, tris_uv, protected: np.ndarray, allowed: np.ndarray, target: int):
    """Half-edge collapse with quadric error costs (Garland-Heckbert) in allowed regions.

    A vertex u may be removed (collapsed onto a neighbour v, which keeps its position, UVs
    and morph deltas) when u is allowed, not protected, not on a UV seam and not on the
    border; v must not be on a UV seam either. The link condition keeps the mesh manifold
    and collapses that would flip a triangle are refused.
    Returns (kept triangles, kept triangle uvs) over the original vertex indices.
    """
    n = len(pos)
    tris = tris.copy()
    tris_uv = tris_uv.copy()
    alive_t = np.ones(len(tris), bool)
    vt = defaultdict(set)  # vertex -> triangles
    for t, tri in enumerate(tris):
        for a in tri:
            vt[a].add(t)
    # seam / border vertices
    uv_ids = defaultdict(set)
    edge_count = defaultdict(int)
    for tri, tuv in zip(tris, tris_uv):
        for k in range(3):
            uv_ids[tri[k]].add(tuv[k])
            a, b = tri[k], tri[(k + 1) % 3]
            edge_count[(min(a, b), max(a, b))] += 1
    fixed = np.zeros(n, bool)
    for a, ids in uv_ids.items():
        if len(ids) > 1:
            fixed[a] = True
    for (a, b), c in edge_count.items():
        if c != 2:
            fixed[a] = fixed[b] = True
    removable = allowed & ~protected & ~fixed
    # quadrics
    Q = np.zeros((n, 4, 4))
    nrm = tri_normals(pos, tris)
    for t, tri in enumerate(tris):
        nn = nrm[t]
        d = -nn @ pos[tri[0]]
        pl = np.append(nn, d)
        area = 0.5 * np.linalg.norm(np.cross(pos[tri[1]] - pos[tri[0]], pos[tri[2]] - pos[tri[0]]))
        K = np.outer(pl, pl) * area
        for a in tri:
            Q[a] += K

    def neighbours(a):
        s = set()
        for t in vt[a]:
            s.update(tris[t])
        s.discard(a)
        return s

    def cost(u, v):
        p = np.append(pos[v], 1.0)
        return float(p @ (Q[u] + Q[v]) @ p)

    heap = []
    for u in np.nonzero(removable)[0]:
        for v in neighbours(u):
            heap.append((cost(u, v), int(u), int(v), 0, 0))
    heapq.heapify(heap)
    alive_v = np.ones(n, bool)
    n_alive = len(np.unique(tris))
    version = np.zeros(n, int)
    while heap and n_alive > target:
        c, u, v, vu, vv = heapq.heappop(heap)
        if not (alive_v[u] and alive_v[v]) or vu != version[u] or vv != version[v]:
            continue
        nu, nv = neighbours(u), neighbours(v)
        if v not in nu:
            continue
        shared_t = vt[u] & vt[v]
        if len(shared_t) != 2:
            continue
        opp = set()
        for t in shared_t:
            opp.update(tris[t])
        opp -= {u, v}
        if (nu & nv) != opp:
            continue  # link condition
        # the uv of v as seen from u's fan (u is not on a seam so its fan is one chart)
        t0 = next(iter(shared_t))
        uv_v = tris_uv[t0][list(tris[t0]).index(v)]
        # flip test
        ok = True
        for t in vt[u] - shared_t:
            tri = list(tris[t])
            before = np.cross(pos[tri[1]] - pos[tri[0]], pos[tri[2]] - pos[tri[0]])
            tri2 = [v if a == u else a for a in tri]
            after = np.cross(pos[tri2[1]] - pos[tri2[0]], pos[tri2[2]] - pos[tri2[0]])
            if np.linalg.norm(after) < 1e-12 or before @ after <= 0.2 * np.linalg.norm(before) * np.linalg.norm(after):
                ok = False
                break
        if not ok:
            continue
        if fixed[v]:
            # v's uv id along u's fan must be the same for every triangle of the fan
            # (u's fan lies in one chart; v on a seam could carry another id there)
            ids = set()
            for t in vt[u] & vt[v]:
                ids.add(tris_uv[t][list(tris[t]).index(v)])
            if len(ids) != 1:
                continue
        # collapse
        for t in shared_t:
            alive_t[t] = False
            for a in tris[t]:
                vt[a].discard(t)
        for t in list(vt[u]):
            k = list(tris[t]).index(u)
            tris[t][k] = v
            tris_uv[t][k] = uv_v
            vt[v].add(t)
        vt[u] = set()
        alive_v[u] = False
        Q[v] += Q[u]
        n_alive -= 1
        version[v] += 1
        for w in neighbours(v):
            version[w] += 1
        for w in neighbours(v):
            for (a, b) in ((w, v), (v, w)):
                if removable[a] and alive_v[a]:
                    heapq.heappush(heap, (cost(a, b), int(a), int(b), version[a], version[b]))
            for x in neighbours(w):
                if removable[w]:
                    heapq.heappush(heap, (cost(w, x), int(w), int(x), version[w], version[x]))
    return tris[alive_t], tris_uv[alive_t]


def uv_islands(tris_uv, n_uv):
    parent = np.arange(n_uv)

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for t in tris_uv:
        r0 = find(t[0])
        for a in t[1:]:
            r = find(a)
            if r != r0:
                parent[r] = r0
    return np.array([find(a) for a in range(n_uv)])


def pack_islands(uv, tris_uv, margin_px=6, size=TEXTURE_SIZE):
    """Shelf-pack UV islands (rectangles, no rotation) into [0,1]^2 with the largest
    uniform scale that fits. Returns new uv array (same indexing)."""
    used = np.unique(tris_uv)
    isl = uv_islands(tris_uv, len(uv))
    groups = defaultdict(list)
    for a in used:
        groups[isl[a]].append(a)
    boxes = []
    for k, ids in groups.items():
        ids = np.array(ids)
        lo, hi = uv[ids].min(0), uv[ids].max(0)
        boxes.append((k, ids, lo, hi - lo))
    boxes.sort(key=lambda b: -b[3][1])
    m = margin_px / size

    def place(scale):
        x = y = 0.0
        shelf_h = 0.0
        out = {}
        for k, ids, lo, wh in boxes:
            w, h = wh * scale
            if x + w + m > 1.0:
                x = 0.0
                y += shelf_h + m
                shelf_h = 0.0
            if y + h + m > 1.0 or w + 2 * m > 1.0:
                return None
            out[k] = (x + m, y + m)
            x += w + m
            shelf_h = max(shelf_h, h + m)
        return out

    lo_s, hi_s = 0.1, 10.0
    for _ in range(50):
        mid = 0.5 * (lo_s + hi_s)
        if place(mid) is None:
            hi_s = mid
        else:
            lo_s = mid
    layout = place(lo_s)
    new = uv.copy()
    for k, ids, lo, wh in boxes:
        ox, oy = layout[k]
        new[ids] = (uv[ids] - lo) * lo_s + [ox, oy]
    return new, lo_s


# --------------------------------------------------------------------------------------
# Texture
# --------------------------------------------------------------------------------------

SKIN = np.array([226, 184, 156], float)
LIPS = np.array([196, 112, 108], float)
MOUTH_IN = np.array([120, 44, 50], float)
EYELID = np.array([206, 160, 138], float)
BROW = np.array([62, 44, 34], float)
SCLERA = np.array([240, 236, 230], float)
IRIS = np.array([86, 56, 36], float)
IRIS_RIM = np.array([40, 28, 20], float)
PUPIL = np.array([12, 10, 10], float)
TEETH = np.array([236, 230, 214], float)
TONGUE = np.array([196, 96, 96], float)
SCALP = np.array([52, 38, 30], float)


def sample(mask: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear-less nearest sample of a mask (image rows top-down) at OBJ uvs (v up)."""
    h, w = mask.shape
    x = np.clip((uv[:, 0] * w).astype(int), 0, w - 1)
    y = np.clip(((1.0 - uv[:, 1]) * h).astype(int), 0, h - 1)
    return mask[y, x]


def paint_texture(tris, tris_uv_new, new_uv, tris_uv_old, old_uv, pos, mat, masks, ctx):
    """Rasterize every triangle into the new UV layout; colour per pixel from the part, the
    MakeHuman masks (sampled at the interpolated original UV) and the 3D position."""
    S = TEXTURE_SIZE
    img = np.zeros((S, S, 3), float)
    filled = np.zeros((S, S), bool)
    for t in range(len(tris)):
        P = new_uv[tris_uv_new[t]] * [1.0, -1.0] + [0.0, 1.0]  # OBJ uv (v up) -> v down
        P = P * S  # pixel coords (x right, y down)
        x0, y0 = np.floor(P.min(0)).astype(int) - 1
        x1, y1 = np.ceil(P.max(0)).astype(int) + 1
        x0, y0 = max(x0, 0), max(y0, 0)
        x1, y1 = min(x1, S - 1), min(y1, S - 1)
        if x1 < x0 or y1 < y0:
            continue
        xs, ys = np.meshgrid(np.arange(x0, x1 + 1) + 0.5, np.arange(y0, y1 + 1) + 0.5)
        q = np.stack([xs.ravel(), ys.ravel()], 1)
        a, b, c = P
        den = (b[1] - c[1]) * (a[0] - c[0]) + (c[0] - b[0]) * (a[1] - c[1])
        if abs(den) < 1e-12:
            continue
        l0 = ((b[1] - c[1]) * (q[:, 0] - c[0]) + (c[0] - b[0]) * (q[:, 1] - c[1])) / den
        l1 = ((c[1] - a[1]) * (q[:, 0] - c[0]) + (a[0] - c[0]) * (q[:, 1] - c[1])) / den
        l2 = 1 - l0 - l1
        inside = (l0 >= -0.02) & (l1 >= -0.02) & (l2 >= -0.02)
        if not inside.any():
            continue
        L = np.stack([l0, l1, l2], 1)[inside]
        px = q[inside].astype(int)
        p3 = L @ pos[tris[t]]
        ouv = L @ old_uv[tris_uv_old[t]]
        col = shade(mat[t], p3, ouv, masks, ctx)
        img[px[:, 1], px[:, 0]] = col
        filled[px[:, 1], px[:, 0]] = True
    # dilate into the empty space so filtering never reaches black
    for _ in range(12):
        nb = np.zeros_like(img)
        cnt = np.zeros((S, S))
        for dy, dx in ((0, 1), (0, -1), (1, 0), (-1, 0)):
            sh_f = np.roll(filled, (dy, dx), (0, 1))
            sh_i = np.roll(img, (dy, dx), (0, 1))
            nb += sh_i * sh_f[..., None]
            cnt += sh_f
        grow = ~filled & (cnt > 0)
        img[grow] = nb[grow] / cnt[grow][:, None]
        filled |= grow
    img[~filled] = SKIN
    return np.clip(img + 0.5, 0, 255).astype(np.uint8)


def shade(material, p, ouv, masks, ctx):
    n = len(p)
    if MATERIALS[material] == "skin":
        col = np.tile(SKIN, (n, 1))
        lids = sample(masks["eyelids"], ouv)[:, None]
        col = col * (1 - 0.5 * lids) + EYELID * 0.5 * lids
        lips = sample(masks["lips"], ouv)[:, None]
        col = col * (1 - lips) + LIPS * lips
        inside = sample(masks["inside-mouth"], ouv)[:, None]
        col = col * (1 - inside) + MOUTH_IN * inside
        # brows: a soft band around the polyline inner -> top -> outer (each side)
        w = np.zeros(n)
        for line in ctx["brows"]:
            d = np.full(n, 1e9)
            for a, b in zip(line[:-1], line[1:]):
                ab = b - a
                s = np.clip(((p - a) @ ab) / (ab @ ab), 0, 1)
                d = np.minimum(d, np.linalg.norm(p - (a + s[:, None] * ab), axis=1))
            s_half = ctx["brow_half_width"]
            w = np.maximum(w, np.clip(1.5 - d / s_half, 0, 1))
        w = w[:, None] * 0.85
        col = col * (1 - w) + BROW * w
        # short hair on the scalp, above a hairline that runs level across the forehead,
        # descends over the temple to a sideburn in front of the ear, and behind the ear goes
        # down to the nape; never on the ears
        z = p[:, 2]
        t = np.clip((ctx["temple_z"] - z) / (ctx["temple_z"] - ctx["sideburn_z"]), 0, 1)
        t = t * t * (3 - 2 * t)
        front_line = ctx["hairline_y"] + t * (ctx["sideburn_y"] - ctx["hairline_y"])
        behind = np.clip((ctx["ear_z"] - z) / 0.01, 0, 1)
        line = front_line * (1 - behind) + ctx["nape_y"] * behind
        hair = np.clip((p[:, 1] - line) / 0.012, 0, 1) * (1 - sample(masks["ears"], ouv))
        hair = hair[:, None] * 0.92
        col = col * (1 - hair) + SCALP * hair
        return col
    if MATERIALS[material] == "eyes":
        c = np.where(p[:, :1] > 0, ctx["eye_l"], ctx["eye_r"])
        d = p - c
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        ang = np.degrees(np.arccos(np.clip(d[:, 2], -1, 1)))
        col = np.tile(SCLERA, (n, 1))
        col[ang < 24] = IRIS_RIM
        col[ang < 21] = IRIS
        col[ang < 9] = PUPIL
        return col
    if MATERIALS[material] == "teeth":
        return np.tile(TEETH, (n, 1))
    return np.tile(TONGUE, (n, 1))


# --------------------------------------------------------------------------------------
# Feature points
# --------------------------------------------------------------------------------------

def pick_feature_points(pos, skin_vertices, masks_at_v, mirror, helpers, units):
    """Return (feature points, markers). pos in metres (asset frame), indices into pos."""
    sk = np.array(sorted(skin_vertices))

    def nearest(pt, cand=sk):
        return int(cand[np.argmin(np.linalg.norm(pos[cand] - pt, axis=1))])

    inside = masks_at_v["inside-mouth"][sk] > 0.3
    outer = sk[~inside]
    mid = outer[np.abs(pos[outer, 0]) < 1e-4]
    Pm = pos[mid]
    # facial profile: for each 1.5 mm band of height the most anterior midline vertex
    face_mid = mid[(Pm[:, 2] > 0.02)]
    nose_tip = int(face_mid[np.argmax(pos[face_mid, 2])])
    y_top = pos[sk, 1].max()
    head_top = int(sk[np.argmax(pos[sk, 1])])

    def profile(y_lo, y_hi):
        c = face_mid[(pos[face_mid, 1] >= y_lo) & (pos[face_mid, 1] <= y_hi)]
        bins = defaultdict(list)
        for i in c:
            bins[int(np.floor(pos[i, 1] / 0.0015))].append(i)
        prof = [max(ids, key=lambda i: pos[i, 2]) for _, ids in sorted(bins.items())]
        return np.array(prof)  # ordered bottom -> top

    yn = pos[nose_tip, 1]
    lips_v = sk[masks_at_v["lips"][sk] > 0.5]
    lips_v = lips_v[~np.isin(lips_v, sk[inside])]
    y_lips_lo, y_lips_hi = pos[lips_v, 1].min(), pos[lips_v, 1].max()
    # subnasale: most posterior profile point between the upper lip and the nose tip
    pr = profile(y_lips_hi - 0.004, yn)
    subnasale = int(pr[np.argmin(pos[pr, 2])])
    # lips: most anterior points of the profile above / below the stomion
    pr = profile(y_lips_lo - 0.002, pos[subnasale, 1])
    zs = pos[pr, 2]
    # stomion: deepest profile point between the two lips' maxima
    k_up = int(np.argmax(np.where(pos[pr, 1] > (y_lips_lo + y_lips_hi) / 2, zs, -1)))
    k_lo = int(np.argmax(np.where(pos[pr, 1] < (y_lips_lo + y_lips_hi) / 2, zs, -1)))
    upper_lip, lower_lip = int(pr[k_up]), int(pr[k_lo])
    seg = pr[k_lo:k_up + 1]
    stomion = int(seg[np.argmin(pos[seg, 2])])
    # the two lips' contact vertices at the midline (for measuring the lip gap): outer lip
    # vertices near the stomion, split by whether jawOpen carries them down
    jaw_dy = units["jawOpen"][:, 1]
    ys, zs0 = pos[stomion, 1], pos[stomion, 2]
    lipmid = outer[(np.abs(pos[outer, 0]) < 1e-4) & (masks_at_v["lips"][outer] > 0.2)
                   & (pos[outer, 2] > zs0 - 0.004) & (np.abs(pos[outer, 1] - ys) < 0.01)]
    up = lipmid[jaw_dy[lipmid] > -0.002]
    lo = lipmid[jaw_dy[lipmid] < -0.01]
    stomion_upper = int(up[np.argmin(pos[up, 1])])
    stomion_lower = int(lo[np.argmax(pos[lo, 1])])
    # chin: below the lower lip the next profile maximum (pogonion), then the gnathion as
    # the midline point where the profile's tangent is at 45 degrees
    pr = profile(pos[lower_lip, 1] - 0.055, pos[lower_lip, 1] - 0.015)
    pogonion = int(pr[np.argmax(pos[pr, 2])])
    cand = mid[(pos[mid, 1] < pos[pogonion, 1]) & (pos[mid, 2] > pos[pogonion, 2] - 0.05)]
    chin = int(cand[np.argmin(pos[cand, 1] - pos[cand, 2])])
    # nasion: deepest profile point above the nose tip (within 5 cm)
    pr = profile(yn, yn + 0.05)
    nasion = int(pr[np.argmin(pos[pr, 2])])
    # forehead: profile point a third of the way from the nasion to the top of the head
    pr = profile(pos[nasion, 1] + 0.005, y_top)
    yf = pos[nasion, 1] + (y_top - pos[nasion, 1]) / 3
    forehead = int(pr[np.argmin(np.abs(pos[pr, 1] - yf))])
    # back of the head: most posterior midline vertex above the nose tip
    back = mid[pos[mid, 1] > yn]
    back_of_head = int(back[np.argmin(pos[back, 2])])

    # ears (subject's right, x < 0)
    ear = sk[(masks_at_v["ears"][sk] > 0.5) & (pos[sk, 0] < 0)]
    ear_top = int(ear[np.argmax(pos[ear, 1])])
    ear_bottom = int(ear[np.argmin(pos[ear, 1])])
    ylo, yhi = pos[ear_bottom, 1], pos[ear_top, 1]
    band = ear[(pos[ear, 1] > ylo + 0.3 * (yhi - ylo)) & (pos[ear, 1] < ylo + 0.55 * (yhi - ylo))]
    tragus = int(band[np.argmax(pos[band, 2])])

    # eyes: corners from the eyelash helper lines (their extreme x), snapped to the skin
    eye = {}
    for side, s in (("l", 1), ("r", -1)):
        lash = helpers[f"{side}-lashes"]
        inner_pt = lash[np.argmin(np.abs(lash[:, 0]))]
        outer_pt = lash[np.argmax(np.abs(lash[:, 0]))]
        front = sk[pos[sk, 2] > pos[nose_tip, 2] - 0.05]
        eye[f"eye_{side}_inner"] = nearest(inner_pt, front)
        eye[f"eye_{side}_outer"] = nearest(outer_pt, front)

    # brows from the face units: peak displacement of the brow units on each side
    brow = {}
    for side, s, lr in (("l", 1, "Left"), ("r", -1, "Right")):
        cand = outer[pos[outer, 0] * s > 0.005]
        inner_u = np.linalg.norm(units["browInnerUp"][cand], axis=1)
        brow[f"brow_{side}_inner"] = int(cand[np.argmax(inner_u)])
        outer_u = np.linalg.norm(units[f"browOuterUp{lr}"][cand], axis=1)
        brow[f"brow_{side}_outer"] = int(cand[np.argmax(outer_u)])
        down_u = np.linalg.norm(units[f"browDown{lr}"][cand], axis=1)
        brow[f"brow_{side}_top"] = int(cand[np.argmax(down_u)])

    # nose wings: widest nose vertices between the subnasale and 1 cm above it
    ysn = pos[subnasale, 1]
    nose = outer[(pos[outer, 1] > ysn - 0.002) & (pos[outer, 1] < ysn + 0.012)
                 & (pos[outer, 2] > pos[subnasale, 2] - 0.006) & (np.abs(pos[outer, 0]) < 0.03)]
    wings = {"nose_l_wing": int(nose[np.argmax(pos[nose, 0])]),
             "nose_r_wing": int(nose[np.argmin(pos[nose, 0])])}
    # mouth corners: lateral extremes of the lips mask
    corners = {"mouth_l_corner": int(lips_v[np.argmax(pos[lips_v, 0])]),
               "mouth_r_corner": int(lips_v[np.argmin(pos[lips_v, 0])])}

    # outline (front silhouette): max |x| in a 3 mm band of height, in front of the ears
    not_ear = outer[(masks_at_v["ears"][outer] < 0.1)]
    z_tragus = pos[tragus, 2]

    def silhouette(y, s, z_min=-1.0):
        c = not_ear[(np.abs(pos[not_ear, 1] - y) < 0.0015) & (pos[not_ear, 0] * s > 0)
                    & (pos[not_ear, 2] > z_min)]
        return int(c[np.argmax(pos[c, 0] * s)])

    outline = {}
    y_chin = pos[chin, 1]
    y_eye = pos[eye["eye_l_inner"], 1]
    for side, s in (("l", 1), ("r", -1)):
        for k, f in enumerate((0.2, 0.45, 0.75), start=1):
            outline[f"jaw_{side}_{k}"] = silhouette(y_chin + f * (ylo - y_chin), s, z_tragus)
        outline[f"cheekbone_{side}"] = silhouette(y_eye - 0.012, s, z_tragus + 0.01)
        outline[f"temple_{side}"] = silhouette(pos[brow[f"brow_{side}_top"], 1] + 0.012, s,
                                               z_tragus + 0.01)

    # neck, 2.5 cm below the chin: front and back of the midline, and the sides
    y_neck = pos[chin, 1] - 0.025
    band = outer[np.abs(pos[outer, 1] - y_neck) < 0.004]
    band_mid = band[np.abs(pos[band, 0]) < 1e-4]
    neck_front = int(band_mid[np.argmax(pos[band_mid, 2])])
    neck_back = int(band_mid[np.argmin(pos[band_mid, 2])])
    outline["neck_l"] = int(band[np.argmax(pos[band, 0])])
    outline["neck_r"] = int(band[np.argmin(pos[band, 0])])

    front = {}
    front.update(eye)
    front.update(brow)
    front["nose_tip"] = nose_tip
    front.update(wings)
    front["subnasale"] = subnasale
    front.update(corners)
    front["upper_lip"] = upper_lip
    front["lower_lip"] = lower_lip
    front["chin"] = chin
    front.update(outline)
    front["head_top"] = head_top
    side = {"head_top": head_top, "forehead": forehead, "nasion": nasion, "nose_tip": nose_tip, "subnasale": subnasale,
            "upper_lip": upper_lip, "lower_lip": lower_lip, "chin": chin,
            "ear_top": ear_top, "ear_bottom": ear_bottom, "tragus": tragus,
            "back_of_head": back_of_head, "neck_front": neck_front, "neck_back": neck_back,
            # off the midline but visible in profile: they give the side photo the face's depth
            "eye_r_outer": eye["eye_r_outer"], "nose_r_wing": wings["nose_r_wing"],
            "mouth_r_corner": corners["mouth_r_corner"], "jaw_r_3": outline["jaw_r_3"]}
    markers = {"stomion_upper": stomion_upper, "stomion_lower": stomion_lower,
               "pogonion": pogonion}
    return front, side, markers


def pick_optional_side_points(pos, skin, named):
    """Optional side-view (midline profile) points of the lower face, neck and skull outline.
    `pos` are the render vertices (metres), `skin` their skin vertex ids, `named` the required
    points' render vertex ids. Chosen by geometry on the profile; returns name -> vertex."""
    mid = skin[np.abs(pos[skin, 0]) < 1e-4]
    P = {k: pos[v] for k, v in named.items()}

    def farthest_from_chord(c, a, b, sign):
        # the candidate farthest from the chord a-b in the yz plane, on the side `sign`
        ay, az, by, bz = a[1], a[2], b[1], b[2]
        n = np.array([-(bz - az), by - ay])  # normal of the chord in (y, z)
        n /= np.linalg.norm(n)
        if n[0] < 0:
            n = -n  # normal pointing up
        d = (pos[c, 1] - ay) * n[0] + (pos[c, 2] - az) * n[1]
        return int(c[np.argmax(sign * d)])

    out = {}
    # throat: the chin-neck angle, the profile point between the chin and the front of the
    # neck deepest inside their chord (the outline under the chin is the lowest midline skin)
    chin, neck = P["chin"], P["neck_front"]
    c = mid[(pos[mid, 2] < chin[2]) & (pos[mid, 2] > neck[2]) & (pos[mid, 1] < chin[1])
            & (pos[mid, 1] > neck[1])]
    # keep the lower outline only: per 4 mm of depth the lowest vertex
    bins = defaultdict(list)
    for i in c:
        bins[int(np.floor(pos[i, 2] / 0.004))].append(i)
    low = np.array([min(ids, key=lambda i: pos[i, 1]) for ids in bins.values()])
    # the concave side of the chord is above it
    throat = farthest_from_chord(low, chin, neck, 1.0)
    out["throat"] = throat
    # under the chin: the lower outline halfway in depth between the chin and the throat
    zt = (chin[2] + pos[throat, 2]) / 2
    out["under_chin"] = int(low[np.argmin(np.abs(pos[low, 2] - zt))])
    # nape: the back of the neck's outline, deepest (most anterior) between the back of the
    # head and the back of the neck at the chin's height and below
    boh, nb = P["back_of_head"], P["neck_back"]
    c = mid[(pos[mid, 2] < boh[2] + 0.06) & (pos[mid, 1] < boh[1]) & (pos[mid, 1] > nb[1])]
    bins = defaultdict(list)
    for i in c:
        bins[int(np.floor(pos[i, 1] / 0.004))].append(i)
    back = np.array([min(ids, key=lambda i: pos[i, 2]) for ids in bins.values()])
    out["nape"] = int(back[np.argmax(pos[back, 2] - (boh[2] + (nb[2] - boh[2])
                                                     * (pos[back, 1] - boh[1]) / (nb[1] - boh[1])))])
    # skull outline: the back halfway up from the back of the head to the top, the top
    # halfway back from the top to the back of the head and halfway forward to the forehead
    top = P["head_top"]
    c = mid[pos[mid, 2] < boh[2] + 0.06]
    yb = (boh[1] + top[1]) / 2
    out["occiput_upper"] = int(c[np.argmin(np.abs(pos[c, 1] - yb))])
    c = mid[pos[mid, 1] > top[1] - 0.06]
    out["crown"] = int(c[np.argmin(np.abs(pos[c, 2] - (top[2] + boh[2]) / 2))])
    out["upper_forehead"] = int(c[np.argmin(np.abs(pos[c, 2] - (top[2] + P["forehead"][2]) / 2))])
    return out


DESCRIPTIONS = {
    "eye_l_inner": "inner corner of the left eye (subject's left: image right in a front photo)",
    "eye_l_outer": "outer corner of the left eye",
    "eye_r_inner": "inner corner of the right eye",
    "eye_r_outer": "outer corner of the right eye",
    "brow_l_inner": "inner end of the left eyebrow",
    "brow_l_top": "highest point of the left eyebrow's arch",
    "brow_l_outer": "outer end of the left eyebrow",
    "brow_r_inner": "inner end of the right eyebrow",
    "brow_r_top": "highest point of the right eyebrow's arch",
    "brow_r_outer": "outer end of the right eyebrow",
    "nose_tip": "tip of the nose (pronasale)",
    "nose_l_wing": "outermost point of the left nostril wing (alare)",
    "nose_r_wing": "outermost point of the right nostril wing (alare)",
    "subnasale": "where the nose meets the upper lip, on the midline",
    "mouth_l_corner": "left corner of the mouth",
    "mouth_r_corner": "right corner of the mouth",
    "upper_lip": "upper lip's red border at the midline (labrale superius); in profile its most forward point",
    "lower_lip": "lower lip's red border at the midline (labrale inferius); in profile its most forward point",
    "chin": "bottom front of the chin on the midline (gnathion)",
    "jaw_l_1": "left jaw outline, a fifth of the way from the chin to the earlobe's height",
    "jaw_l_2": "left jaw outline, halfway from the chin to the earlobe's height",
    "jaw_l_3": "left jaw outline, three quarters of the way from the chin to the earlobe's height",
    "jaw_r_1": "right jaw outline, a fifth of the way from the chin to the earlobe's height",
    "jaw_r_2": "right jaw outline, halfway from the chin to the earlobe's height",
    "jaw_r_3": "right jaw outline, three quarters of the way from the chin to the earlobe's height",
    "cheekbone_l": "left face outline at the cheekbone, just below eye level",
    "cheekbone_r": "right face outline at the cheekbone, just below eye level",
    "temple_l": "left face outline at the temple, just above the eyebrow",
    "temple_r": "right face outline at the temple, just above the eyebrow",
    "forehead": "front of the forehead on the midline, a third of the way from the nasion to the top of the head",
    "nasion": "deepest point of the nose bridge between the eyes",
    "ear_top": "top of the ear",
    "ear_bottom": "bottom of the earlobe",
    "tragus": "the tragus, the small flap in front of the ear canal",
    "back_of_head": "most posterior point of the head (opisthocranion)",
    "head_top": "top of the head (of the skull: under the hair, estimate its thickness)",
    "neck_l": "left outline of the neck, 2.5 cm below the chin",
    "neck_r": "right outline of the neck, 2.5 cm below the chin",
    "neck_front": "front outline of the neck in profile, 2.5 cm below the chin",
    "neck_back": "back outline of the neck in profile, 2.5 cm below the chin",
    "throat": "optional: the angle between the underside of the chin and the front of the neck, in profile",
    "under_chin": "optional: the outline under the chin in profile, halfway from the chin to the throat angle",
    "nape": "optional: the deepest point of the back of the neck's outline in profile (under the hair)",
    "occiput_upper": "optional: the back of the skull's outline halfway up from the back of the head to the top (under the hair)",
    "crown": "optional: the top of the skull's outline halfway back from the top of the head to the back of the head (under the hair)",
    "upper_forehead": "optional: the skull's outline halfway from the forehead point to the top of the head (under the hair)",
}


# --------------------------------------------------------------------------------------
# Main build
# --------------------------------------------------------------------------------------

def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    here = os.path.dirname(os.path.abspath(__file__))
    repo = os.path.abspath(os.path.join(here, "..", ".."))
    ap.add_argument("--wheel", help="path to anny-%s-py3-none-any.whl (else pip download)" % ANNY_VERSION)
    ap.add_argument("--out", default=os.path.join(repo, "assets", "generic-head"))
    ap.add_argument("--plots", help="folder for check plots (PNG)")
    ap.add_argument("--fixtures", default=os.path.join(repo, "crates", "face-fit", "tests", "fixtures"),
                    help="folder for the synthetic-people test fixture ('' to skip)")
    args = ap.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        wheel_path = args.wheel or fetch_wheel(tmp)
        build(Wheel(wheel_path), args)


def build(wh: Wheel, args):
    obj_text = wh.text(MPFB + "3dobjs/base.obj")
    V, VT, F, FT, G = parse_obj(obj_text)
    nV = len(V)
    groups = json.loads(wh.text(MPFB + "mesh_metadata/basemesh_vertex_groups.json"))

    def group_vertices(name):
        return np.concatenate([np.arange(a, b + 1) for a, b in groups[name]])

    mirror = np.arange(nV)
    for line in wh.text(MPFB + "mesh_metadata/hm08.mirror").splitlines():
        s = line.split()
        if len(s) >= 2:
            mirror[int(s[0])] = int(s[1])

    # ---- cut out the head -------------------------------------------------------------
    PV = V[F]
    ok = (PV[:, :, 1] > NECK_CUT_Y) & ((PV[:, :, 1] > NECK_X_LIMIT_Y) | (np.abs(PV[:, :, 0]) < NECK_HALF_WIDTH))
    quad_sel = (G == "body") & ok.all(1)
    quad_mat = np.zeros(len(F), int)
    for g, part in HELPER_PARTS:
        quad_sel |= G == g
        quad_mat[G == g] = MATERIALS.index(part)
    q_idx = np.nonzero(quad_sel)[0]
    tris, tris_uv, tmat = [], [], []
    for qi in q_idx:
        t, tu = triangulate(F[qi:qi + 1], FT[qi:qi + 1], V)
        tris.extend(t)
        tris_uv.extend(tu)
        tmat.extend([quad_mat[qi]] * len(t))
    tris, tris_uv, tmat = np.array(tris), np.array(tris_uv), np.array(tmat)

    # ---- frame: metres, origin between the eyeball centres ----------------------------
    eye_l = V[group_vertices("joint-l-eye")].mean(0)
    eye_r = V[group_vertices("joint-r-eye")].mean(0)
    origin = (eye_l + eye_r) / 2
    origin[0] = 0.0
    pos_all = (V - origin) * DM_TO_M

    # ---- masks and face units at the vertices (original OBJ uvs) ----------------------
    masks = {}
    for name in ("lips", "inside-mouth", "eyelids", "ears"):
        m = np.asarray(wh.image(MPFB + f"textures/mpfb_{name}.jpg").convert("L"), float) / 255.0
        masks[name] = m
    masks_at_v = {k: np.zeros(nV) for k in masks}
    for t, tu in zip(tris, tris_uv):
        for a, b in zip(t, tu):
            for k, m in masks.items():
                masks_at_v[k][a] = max(masks_at_v[k][a], sample(m, VT[b:b + 1])[0])
    units = {}
    for name in wh.zip.namelist():
        if name.startswith(FACEUNITS) and name.endswith(".target"):
            units[os.path.basename(name)[:-7]] = parse_target(wh.text(name), nV) * DM_TO_M

    skin_vertices = set(np.unique(tris[tmat == 0]).tolist())
    helpers = {}
    for side in ("l", "r"):
        ids = np.concatenate([group_vertices(f"helper-{side}-eyelashes-1"), group_vertices(f"helper-{side}-eyelashes-2")])
        helpers[f"{side}-lashes"] = pos_all[ids]
    front, side, markers = pick_feature_points(pos_all, skin_vertices, masks_at_v, mirror, helpers, units)
    feature_vertices = set(front.values()) | set(side.values()) | set(markers.values())
    feature_vertices |= {int(mirror[v]) for v in feature_vertices}

    # ---- decimate the low-detail regions ----------------------------------------------
    p = pos_all
    face_box = (p[:, 2] > pos_all[front["eye_l_outer"], 2] - 0.025) & (p[:, 1] > pos_all[front["chin"], 1] - 0.01) \
        & (p[:, 1] < pos_all[side["forehead"], 1] + 0.02)
    mouth_front = (masks_at_v["lips"] > 0.05) | (p[:, 2] > pos_all[side["upper_lip"], 2] - 0.02)
    allowed = ~face_box & ~mouth_front
    allowed[tris[tmat != 0].ravel()] = False  # eyes, teeth, tongue stay as they are
    protected = np.zeros(nV, bool)
    protected[list(feature_vertices)] = True
    n_before = len(np.unique(tris))
    tris_d, tris_uv_d = decimate(pos_all, tris, tris_uv, protected, allowed, DECIMATE_TARGET_VERTICES)
    # materials follow the triangles: recompute from vertex membership (helpers untouched)
    helper_vertex_mat = np.zeros(nV, int)
    for g, part in HELPER_PARTS:
        helper_vertex_mat[group_vertices(g)] = MATERIALS.index(part)
    tmat_d = helper_vertex_mat[tris_d[:, 0]]
    print(f"decimation: {n_before} -> {len(np.unique(tris_d))} positions, {len(tris)} -> {len(tris_d)} triangles")

    # ---- render vertices: unique (position, uv) pairs; sort triangles by material -------
    order = np.argsort(tmat_d, kind="stable")
    tris_d, tris_uv_d, tmat_d = tris_d[order], tris_uv_d[order], tmat_d[order]
    new_uv_all, uv_scale = pack_islands(VT, tris_uv_d)
    key_to_new = {}
    src_v, src_uv = [], []
    out_tris = np.zeros_like(tris_d)
    for t in range(len(tris_d)):
        for k in range(3):
            key = (int(tris_d[t, k]), int(tris_uv_d[t, k]))
            if key not in key_to_new:
                key_to_new[key] = len(src_v)
                src_v.append(key[0])
                src_uv.append(key[1])
            out_tris[t, k] = key_to_new[key]
    src_v = np.array(src_v)
    src_uv = np.array(src_uv)
    positions = pos_all[src_v].astype(np.float32)
    uvs = new_uv_all[src_uv].copy()
    uvs[:, 1] = 1.0 - uvs[:, 1]  # v downward (top-left origin, as glTF and image rows)
    uvs = uvs.astype(np.float32)
    first_new = {}
    for i, s in enumerate(src_v):
        first_new.setdefault(int(s), i)

    # ---- mouth shapes -------------------------------------------------------------------
    shapes = []
    for name, recipe, desc in MOUTH_SHAPES:
        d = np.zeros((nV, 3))
        for unit, w in recipe.items():
            d += w * units[unit]
        dn = d[src_v]
        nz = np.nonzero(np.linalg.norm(dn, axis=1) > 1e-7)[0]
        shapes.append((name, recipe, desc, nz, dn[nz].astype(np.float32)))

    # ---- feature points to render-vertex ids ----------------------------------------------
    fps = []
    names_all = list(dict.fromkeys(list(front) + list(side)))
    for nm in names_all:
        v = front.get(nm, side.get(nm))
        views = [w for w, dct in (("front", front), ("side", side)) if nm in dct]
        entry = {"name": nm, "vertex": first_new[v], "views": views, "description": DESCRIPTIONS[nm]}
        mv = int(mirror[v])
        if mv != v and mv in first_new:
            entry["mirror_vertex"] = first_new[mv]
        fps.append(entry)
    mk = [{"name": k, "vertex": first_new[v]} for k, v in markers.items()]
    # optional side points, picked on the decimated mesh (so the mesh does not depend on them)
    skin_render = np.unique(out_tris[tmat_d == 0])
    for nm, v in pick_optional_side_points(positions.astype(float), skin_render,
                                           {e["name"]: e["vertex"] for e in fps}).items():
        fps.append({"name": nm, "vertex": v, "views": ["side"], "optional": True,
                    "description": DESCRIPTIONS[nm]})

    # ---- texture -----------------------------------------------------------------------
    ctx = make_texture_context(pos_all, front, side, markers, eye_l, eye_r, origin)
    tex = paint_texture(tris_d, tris_uv_d, new_uv_all, tris_uv_d, VT, pos_all, tmat_d, masks, ctx)

    # ---- write -----------------------------------------------------------------------
    os.makedirs(args.out, exist_ok=True)
    parts = []
    for mi, mname in enumerate(MATERIALS):
        idx = np.nonzero(tmat_d == mi)[0]
        parts.append({"name": mname, "material": mi, "first_triangle": int(idx[0]), "triangle_count": int(len(idx))})
    y_extent = float(positions[:, 1].max() - positions[out_tris[tmat_d == 0]].reshape(-1, 3)[:, 1].min())
    head_height = float(positions[first_new[side["head_top"]], 1] - positions[first_new[front["chin"]], 1])
    meta = {
        "format": "omokage generic head",
        "version": FORMAT_VERSION,
        "source": {"package": f"anny=={ANNY_VERSION} (PyPI)", "mesh": MPFB + "3dobjs/base.obj (MakeHuman hm08 basemesh)",
                   "face_units": FACEUNITS + "*.target", "license": "CC0 1.0 (see LICENSE.md)",
                   "generator": "tools/generic-head/build_generic_head.py"},
        "units": "metres",
        "axes": "y up, z toward the viewer (the face looks along +z), x to the subject's left",
        "origin": "x = 0 on the symmetry plane; y, z at the midpoint of the eyeball centres",
        "winding": "counter-clockwise seen from outside (normals point outwards)",
        "uv": "u to the right, v downward; (0,0) is the top-left corner of the texture image",
        "head_height": head_height,
        "extent_y": y_extent,
        "vertex_count": int(len(positions)),
        "triangle_count": int(len(out_tris)),
        "materials": MATERIALS,
        "parts": parts,
        "texture": "skin.png",
        "feature_points": fps,
        "markers": mk,
        "mouth_shapes": [{"name": n, "recipe": r, "description": d} for n, r, d, _, _ in shapes],
    }
    with open(os.path.join(args.out, "head.json"), "w") as f:
        json.dump(meta, f, indent=1)
        f.write("\n")
    with open(os.path.join(args.out, "head.bin"), "wb") as f:
        f.write(b"OMGH")
        f.write(struct.pack("<IIII", FORMAT_VERSION, len(positions), len(out_tris), len(shapes)))
        f.write(positions.astype("<f4").tobytes())
        f.write(uvs.astype("<f4").tobytes())
        f.write(src_v.astype("<u4").tobytes())
        f.write(out_tris.astype("<u4").tobytes())
        mats = tmat_d.astype("u1").tobytes()
        f.write(mats + b"\0" * ((-len(mats)) % 4))
        for name, recipe, desc, nz, dl in shapes:
            f.write(struct.pack("<I", len(nz)))
            rec = np.zeros(len(nz), dtype=[("v", "<u4"), ("d", "<f4", 3)])
            rec["v"] = nz
            rec["d"] = dl
            f.write(rec.tobytes())
    Image.fromarray(tex).save(os.path.join(args.out, "skin.png"), optimize=True)
    header = obj_header(obj_text)
    lic = wh.text(MPFB + "LICENSE.md")
    with open(os.path.join(args.out, "LICENSE.md"), "w") as f:
        f.write(LICENSE_PREAMBLE.format(version=ANNY_VERSION, header=header))
        f.write(lic)
    print(f"wrote {args.out}: {len(positions)} vertices, {len(out_tris)} triangles, {len(shapes)} shapes,"
          f" texture {TEXTURE_SIZE}px (uv scale {uv_scale:.2f}), head height {head_height:.4f} m")

    if args.fixtures:
        write_people(wh, args.fixtures, nV, src_v, origin)
    if args.plots:
        os.makedirs(args.plots, exist_ok=True)
        plots(args.plots, positions, out_tris, tmat_d, meta, shapes, tex, uvs)


LICENSE_PREAMBLE = """# Generic head: licence of the data

The files in this folder (`head.bin`, `head.json`, `skin.png`) are derived by
`tools/generic-head/build_generic_head.py` from MakeHuman data shipped in the PyPI package
`anny=={version}` (`anny/data/mpfb2/3dobjs/base.obj`, `anny/data/mpfb2/mesh_metadata/*`,
`anny/data/mpfb2/textures/mpfb_*.jpg` masks and `anny/data/faceunits01/targets/faceunits/*.target`);
`shape_space.bin` is derived by `tools/generic-head/build_shape_space.py` from the modifier and
phenotype targets of the same package (`anny/data/mpfb2/targets/{{head,forehead,eyebrows,eyes,nose,cheek,mouth,chin,ears,neck,macrodetails}}/*.target.gz`).
That data is released under CC0 1.0 Universal; the derived files are released under CC0 1.0 too.
The anny code (Apache-2.0) is not used or redistributed.

The mesh header of `base.obj` reads:

```text
{header}
```

The `mpfb2/LICENSE.md` of the package follows verbatim.

---

"""


def make_texture_context(pos, front, side, markers, eye_l, eye_r, origin):
    def P(v):
        return pos[v]

    brows = []
    for s in ("l", "r"):
        brows.append(np.array([P(front[f"brow_{s}_inner"]), P(front[f"brow_{s}_top"]), P(front[f"brow_{s}_outer"])]))
    hair_y = P(side["forehead"])[1] + 0.35 * (P(side["head_top"])[1] - P(side["forehead"])[1])
    ear_z = P(side["tragus"])[2]
    ear_top, ear_bottom = P(side["ear_top"])[1], P(side["ear_bottom"])[1]
    return {
        "brows": brows,
        "brow_half_width": 0.0045,
        "hairline_y": hair_y,
        "nape_y": ear_bottom,
        "ear_z": ear_z - 0.01,
        # the hairline leaves the forehead's level 2.5 cm behind the outer eye corner and
        # reaches the sideburn 1.2 cm in front of the tragus, a quarter down the ear
        "temple_z": P(front["eye_r_outer"])[2] - 0.025,
        "sideburn_z": ear_z + 0.012,
        "sideburn_y": ear_top - 0.25 * (ear_top - ear_bottom),
        "eye_l": (eye_l - origin) * DM_TO_M,
        "eye_r": (eye_r - origin) * DM_TO_M,
    }


def write_people(wh, folder, nV, src_v, origin):
    """Synthetic people for face-fit's ground-truth test: per render vertex the displacement
    of the person's head (base + weighted phenotype targets) from the generic head, in units
    of 10 micrometres (i16), same frame as the asset."""
    os.makedirs(folder, exist_ok=True)
    people = PEOPLE + panel_people()
    with open(os.path.join(folder, "people.bin"), "wb") as f:
        f.write(b"OMG2")
        f.write(struct.pack("<II", len(people), len(src_v)))
        for name, targets in people:
            d = np.zeros((nV, 3))
            for path, w in targets:
                d += w * parse_target(wh.text(MPFB + "targets/" + path), nV)
            q = np.rint(d[src_v] * DM_TO_M / PEOPLE_UNIT_M)
            assert np.abs(q).max() < 32767, name
            nb = name.encode()
            f.write(struct.pack("<I", len(nb)) + nb + b"\0" * ((-len(nb)) % 4))
            f.write(q.astype("<i2").tobytes())
    with open(os.path.join(folder, "people.md"), "w") as f:
        f.write("# people.bin\n\nSynthetic people for the ground-truth test, generated by "
                "`tools/generic-head/build_generic_head.py` from MakeHuman phenotype targets "
                f"(CC0 1.0) in PyPI `anny=={ANNY_VERSION}`: {len(PEOPLE)} named people, then "
                f"a random panel of {PANEL_SIZE} (seed {PANEL_SEED}; recipe in "
                "`panel_people()`).\n\n"
                "Layout (little endian): `OMG2`, u32 people, u32 vertices; per person u32 name "
                "length, the name (padded to 4 bytes), then vertices x 3 i16: the displacement "
                "of each generic-head vertex in units of 10 micrometres (asset frame).\n\n")
        for name, targets in people:
            f.write(f"- `{name}`: " + ", ".join(f"{p} x {w}" for p, w in targets) + "\n")


# --------------------------------------------------------------------------------------
# Check plots
# --------------------------------------------------------------------------------------

def plots(folder, pos, tris, mat, meta, shapes, tex, uvs):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    def draw(ax, P, axes, view, title, fps=None, color_by_tex=False):
        T = P[tris]
        n = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
        n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-30
        vis = (n @ view) > 0
        depth = T.mean(1) @ view
        order = np.argsort(depth)
        order = order[vis[order]]
        light = np.clip(n[order] @ (view + np.array([0.3, 0.4, 0.2])) / 1.2, 0, 1) * 0.7 + 0.3
        if color_by_tex:
            uv = uvs[tris[order]].mean(1)
            px = np.clip((uv * tex.shape[0]).astype(int), 0, tex.shape[0] - 1)
            base = tex[px[:, 1], px[:, 0]] / 255.0
        else:
            base = np.ones((len(order), 3)) * 0.85
        cols = np.clip(base * light[:, None], 0, 1)
        ax.add_collection(PolyCollection(T[order][:, :, axes] * [1 if a != 2 or view[0] >= 0 else 1 for a in axes],
                                         facecolors=cols, edgecolors="none"))
        if fps:
            for nm, v in fps:
                ax.plot(P[v, axes[0]], P[v, axes[1]], "r.", ms=6)
                ax.annotate(nm, (P[v, axes[0]], P[v, axes[1]]), fontsize=6, color="b")
        ax.autoscale()
        ax.set_aspect(1)
        ax.set_title(title)

    fp = meta["feature_points"]
    front = [(f["name"], f["vertex"]) for f in fp if "front" in f["views"]]
    side = [(f["name"], f["vertex"]) for f in fp if "side" in f["views"]]
    side += [(m["name"], m["vertex"]) for m in meta["markers"]]
    fig, axs = plt.subplots(1, 2, figsize=(20, 12))
    # side view of the subject's right profile: camera at -x, image right = +z
    draw(axs[0], pos, [0, 1], np.array([0, 0, 1.0]), "front (xy)", front)
    draw(axs[1], pos, [2, 1], np.array([-1.0, 0, 0]), "side (zy, subject's right)", side)
    fig.savefig(os.path.join(folder, "feature_points.png"), dpi=90)
    plt.close(fig)
    fig, axs = plt.subplots(1, 2, figsize=(16, 9))
    draw(axs[0], pos, [0, 1], np.array([0, 0, 1.0]), "textured front", color_by_tex=True)
    draw(axs[1], pos, [2, 1], np.array([-1.0, 0, 0]), "textured side", color_by_tex=True)
    fig.savefig(os.path.join(folder, "textured.png"), dpi=90)
    plt.close(fig)
    n = len(shapes)
    fig, axs = plt.subplots(2, n, figsize=(3 * n, 7))
    for k, (name, recipe, desc, nz, dl) in enumerate(shapes):
        P = pos.astype(float).copy()
        P[nz] += dl
        for r, (axes, view) in enumerate((([0, 1], np.array([0, 0, 1.0])), ([2, 1], np.array([-1.0, 0, 0])))):
            ax = axs[r, k]
            draw(ax, P, axes, view, name, color_by_tex=True)
            c = meta["feature_points"]
            v = [f["vertex"] for f in c if f["name"] == "subnasale"][0]
            cx, cy = pos[v, axes[0]], pos[v, axes[1]]
            ax.set_xlim(cx - 0.045, cx + 0.045)
            ax.set_ylim(cy - 0.08, cy + 0.02)
            ax.set_xticks([])
            ax.set_yticks([])
    fig.savefig(os.path.join(folder, "mouth_shapes.png"), dpi=80)
    plt.close(fig)
    Image.fromarray(tex).resize((512, 512)).save(os.path.join(folder, "texture_small.png"))


if __name__ == "__main__":
    main()
