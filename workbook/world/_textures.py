"""Printed-packaging textures and the textured meshes they go on.

PyBullet's own box and cylinder shapes carry no useful texture coordinates,
so each primitive object is drawn with a small OBJ mesh written here, whose
texture is generated from the catalogue recipe (palette, pattern, seed).

Texture layout (square image, `TEXTURE_SIZE` pixels): the top three quarters
are the wrap that goes round the sides (u runs round the perimeter), the
bottom quarter holds the top cap (left half) and the bottom cap (right half).
Generation is deterministic: the same recipe gives the same pixels.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np
from PIL import Image

from ._catalogue import ObjectSpec, TextureSpec
from ..base import WorkbookError, atomic_write

TEXTURE_SIZE = 256
MAX_TEXTURE_SIDE = 512   # pixels a side of the image an object is drawn with: it spans a few hundred camera pixels
WRAP_FRACTION = 0.75  # share of the image height used by the side wrap
_VERSION = "1"  # bump when the generator changes, so caches are rebuilt


def cache_dir() -> Path:
    """Where generated textures and meshes go (`WORKBOOK_CACHE`, default
    ~/.cache/workbook). Nothing there is committed; it is rebuilt on demand."""
    path = Path(os.environ.get("WORKBOOK_CACHE", Path.home() / ".cache" / "workbook"))
    try:
        path.mkdir(parents=True, exist_ok=True)
    except (OSError, ValueError) as exc:
        raise WorkbookError(f"cannot use this cache folder ({getattr(exc, 'strerror', None) or exc})",
                            file=path, field="WORKBOOK_CACHE") from None
    return path


def texture_image(spec: TextureSpec, size: int = TEXTURE_SIZE) -> np.ndarray:
    """(size, size, 3) uint8 RGB image for a texture recipe."""
    rng = np.random.default_rng(spec.seed)
    colours = np.array(spec.colours, dtype=float)
    c0 = colours[0]
    c1 = colours[1 % len(colours)]
    c2 = colours[2 % len(colours)]
    dark = colours[np.argmin(colours.sum(axis=1))]
    y, x = np.mgrid[0:size, 0:size] / size  # image coordinates in [0, 1)
    img = np.broadcast_to(c0, (size, size, 3)).copy()

    def paint(mask, colour):
        img[mask] = colour

    wrap = y < WRAP_FRACTION
    yw = y / WRAP_FRACTION  # 0..1 down the wrap
    p = spec.pattern
    if p == "stripes":
        period = rng.uniform(0.08, 0.14)
        paint(wrap & (((x + yw) / period) % 1.0 < 0.35), c1)
        paint(wrap & (((x + yw) / period) % 1.0 > 0.9), c2)
    elif p == "bands":
        top, bottom = rng.uniform(0.12, 0.22), rng.uniform(0.72, 0.85)
        paint(wrap & ((yw < top) | (yw > bottom)), c1)
        paint(wrap & (np.abs(yw - 0.5) < 0.06), c2)
    elif p == "dots":
        n = rng.integers(6, 10)
        fx, fy = (x * n) % 1.0 - 0.5, (yw * n * 0.75) % 1.0 - 0.5
        paint(wrap & (fx ** 2 + fy ** 2 < 0.09), c1)
        paint(wrap & (yw > 0.85), c2)
    elif p == "checks":
        n = rng.integers(5, 9)
        paint(wrap & (((np.floor(x * n) + np.floor(yw * n)) % 2) == 0) & (yw > 0.3), c1)
        paint(wrap & (yw < 0.25), c2)
    elif p == "label":
        paint(wrap & (np.abs(yw - 0.5) < 0.28), c1)
        paint(wrap & (np.abs(yw - 0.5) < 0.28) & (np.abs(yw - 0.5) > 0.24), c2)
    elif p == "waves":
        phase = rng.uniform(0, 2 * np.pi)
        curve = 0.5 + 0.15 * np.sin(2 * np.pi * 3 * x + phase)
        paint(wrap & (np.abs(yw - curve) < 0.1), c1)
        paint(wrap & (np.abs(yw - curve - 0.2) < 0.03), c2)
    # "Printed text": a few rows of short dark bars, and a round logo.
    for _ in range(int(rng.integers(3, 6))):
        y0 = rng.uniform(0.1, 0.85) * WRAP_FRACTION
        x0 = rng.uniform(0.0, 0.7)
        length = rng.uniform(0.1, 0.3)
        words = ((x - x0) * 40 % 1.0 < 0.8)
        paint((y > y0) & (y < y0 + 0.018) & (x > x0) & (x < x0 + length) & words, dark)
    cx, cy, r = rng.uniform(0.2, 0.8), rng.uniform(0.2, 0.6) * WRAP_FRACTION, rng.uniform(0.05, 0.09)
    paint(((x - cx) ** 2 + (y - cy) ** 2 < r ** 2), c2)
    # Caps: the dominant colour with a border of the first secondary colour.
    cap = ~wrap
    u_cap = (x % 0.5) * 2
    v_cap = (y - WRAP_FRACTION) / (1 - WRAP_FRACTION)
    border = (u_cap < 0.1) | (u_cap > 0.9) | (v_cap < 0.1) | (v_cap > 0.9)
    paint(cap, c0)
    paint(cap & border, c1)
    grain = rng.normal(0.0, 0.015, size=(size, size, 1))
    return (np.clip(img + grain, 0, 1) * 255).round().astype(np.uint8)


def _box_mesh(ext):
    """Vertices, texture coordinates, normals and faces of a box of extents
    `ext`, centred at the origin, with the wrap/caps layout."""
    hx, hy, hz = np.asarray(ext) / 2
    perimeter = 2 * (ext[0] + ext[1])
    # Side faces in order round the box: +x, +y, -x, -y (counter-clockwise seen from above).
    corners = np.array([[hx, -hy], [hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
    lengths = np.linalg.norm(np.diff(corners, axis=0), axis=1)
    u_edges = np.concatenate([[0.0], np.cumsum(lengths)]) / perimeter
    v_lo, v_hi = 1.0 - WRAP_FRACTION, 1.0  # OBJ v runs up the image
    verts, uvs, normals, faces = [], [], [], []
    for i in range(4):
        (x0, y0), (x1, y1) = corners[i], corners[i + 1]
        n = np.array([y1 - y0, -(x1 - x0), 0.0])
        n /= np.linalg.norm(n)
        base = len(verts)
        verts += [[x0, y0, -hz], [x1, y1, -hz], [x1, y1, hz], [x0, y0, hz]]
        uvs += [[u_edges[i], v_lo], [u_edges[i + 1], v_lo], [u_edges[i + 1], v_hi], [u_edges[i], v_hi]]
        normals += [n] * 4
        faces += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    cap_v = (0.0, 1.0 - WRAP_FRACTION)
    for z, sign, u0 in ((hz, 1.0, 0.0), (-hz, -1.0, 0.5)):
        base = len(verts)
        square = [[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]
        if sign < 0:
            square = square[::-1]
        for (x, yv) in square:
            verts.append([x, yv, z])
            uvs.append([u0 + 0.5 * (x / (2 * hx) + 0.5), cap_v[0] + (cap_v[1] - cap_v[0]) * (yv / (2 * hy) + 0.5)])
            normals.append([0.0, 0.0, sign])
        faces += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    return np.array(verts), np.array(uvs), np.array(normals), np.array(faces)


def _cylinder_mesh(diameter, height, segments=32):
    r, hz = diameter / 2, height / 2
    theta = np.linspace(0, 2 * np.pi, segments + 1)
    c, s = np.cos(theta), np.sin(theta)
    v_lo, v_hi = 1.0 - WRAP_FRACTION, 1.0
    u = theta / (2 * np.pi)
    bottom = np.stack([r * c, r * s, -hz * np.ones_like(c)], axis=1)
    top = np.stack([r * c, r * s, hz * np.ones_like(c)], axis=1)
    verts = np.concatenate([bottom, top])
    uvs = np.concatenate([np.stack([u, np.full_like(u, v_lo)], 1), np.stack([u, np.full_like(u, v_hi)], 1)])
    normals = np.concatenate([np.stack([c, s, 0 * c], 1)] * 2)
    k = np.arange(segments)
    n1 = segments + 1
    faces = np.concatenate([np.stack([k, k + 1, n1 + k + 1], 1), np.stack([k, n1 + k + 1, n1 + k], 1)])
    parts = [(verts, uvs, normals, faces)]
    cap_h = 1.0 - WRAP_FRACTION
    for z, sign, u0 in ((hz, 1.0, 0.0), (-hz, -1.0, 0.5)):
        ring = np.stack([r * c[:-1], r * s[:-1], np.full(segments, z)], 1)
        v = np.concatenate([[[0.0, 0.0, z]], ring])
        uv = np.concatenate([[[u0 + 0.25, cap_h / 2]],
                             np.stack([u0 + 0.25 + 0.22 * c[:-1], cap_h / 2 + 0.45 * cap_h * s[:-1]], 1)])
        nrm = np.tile([0.0, 0.0, sign], (segments + 1, 1))
        a, b = 1 + k, 1 + (k + 1) % segments
        f = np.stack([np.zeros_like(k), a, b], 1) if sign > 0 else np.stack([np.zeros_like(k), b, a], 1)
        parts.append((v, uv, nrm, f))
    out_v, out_uv, out_n, out_f, offset = [], [], [], [], 0
    for v, uv, nrm, f in parts:
        out_v.append(v)
        out_uv.append(uv)
        out_n.append(nrm)
        out_f.append(f + offset)
        offset += len(v)
    return tuple(np.concatenate(a) for a in (out_v, out_uv, out_n, out_f))


def _sphere_mesh(diameter, rings=16, segments=32):
    """Vertices, texture coordinates, normals and faces of a sphere of
    `diameter`, centred at the origin: a latitude-longitude grid, u round
    the equator and v from the south pole (0) to the north (1)."""
    theta = np.linspace(0.0, np.pi, rings + 1)[:, None]        # from the north pole down
    phi = np.linspace(0.0, 2 * np.pi, segments + 1)[None, :]
    normals = np.stack(np.broadcast_arrays(np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi),
                                           np.cos(theta)), axis=-1).reshape(-1, 3)
    u, v = np.broadcast_arrays(phi / (2 * np.pi), 1.0 - theta / np.pi)
    uvs = np.column_stack([u.ravel(), v.ravel()])
    i, j = np.meshgrid(np.arange(rings), np.arange(segments), indexing="ij")
    a = (i * (segments + 1) + j).ravel()
    b, c, d = a + segments + 1, a + segments + 2, a + 1
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return normals * diameter / 2, uvs, normals, faces


def obj_text(verts, uvs, normals, faces) -> str:
    """Wavefront OBJ text with one texture coordinate and normal per vertex."""
    lines = ["# generated by workbook.world"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in verts]
    lines += [f"vt {u:.6f} {v:.6f}" for u, v in uvs]
    lines += [f"vn {x:.6f} {y:.6f} {z:.6f}" for x, y, z in normals]
    f1 = np.asarray(faces) + 1
    lines += [f"f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}" for a, b, c in f1]
    return "\n".join(lines) + "\n"


def primitive_assets(spec: ObjectSpec) -> tuple[Path, Path]:
    """Write (once, into the cache) the textured mesh and texture image of a
    primitive object; return their paths. The mesh is centred at the shape's
    centre, before the object's yaw."""
    key = hashlib.sha256(repr((_VERSION, spec.shape, spec.size, spec.texture)).encode()).hexdigest()[:16]
    folder = cache_dir()
    mesh_path = folder / f"{spec.name}-{key}.obj"
    image_path = folder / f"{spec.name}-{key}.png"
    if not image_path.exists():
        pixels = texture_image(spec.texture)
        atomic_write(image_path, lambda tmp: Image.fromarray(pixels).save(tmp, format="PNG"))
    if not mesh_path.exists():
        if spec.shape == "box":
            parts = _box_mesh(spec.size)
        elif spec.shape == "sphere":
            parts = _sphere_mesh(spec.size[0])
        else:
            parts = _cylinder_mesh(spec.size[0], spec.size[2])
        text = obj_text(*parts)
        atomic_write(mesh_path, lambda tmp: Path(tmp).write_text(text))
    return mesh_path, image_path


def camera_texture(path: Path) -> Path:
    """The image to draw a texture file with: `path` itself if it is at most
    MAX_TEXTURE_SIDE pixels a side, else a copy scaled down to that (aspect
    kept, PNG) in the cache, made once per file contents. A 2048-pixel scan
    texture costs the renderer three times the time per view of a 512-pixel
    one, for detail the 640 x 480 camera cannot see (bench/capture.py)."""
    path = Path(path)
    with Image.open(path) as image:
        if max(image.size) <= MAX_TEXTURE_SIDE:
            return path
        key = hashlib.sha256(path.read_bytes()).hexdigest()[:16]
        small = cache_dir() / f"texture-{key}-{MAX_TEXTURE_SIDE}.png"
        if not small.exists():
            copy = image.convert("RGB")
            copy.thumbnail((MAX_TEXTURE_SIDE, MAX_TEXTURE_SIDE), Image.LANCZOS)
            atomic_write(small, lambda tmp: copy.save(tmp, format="PNG"))
    return small
