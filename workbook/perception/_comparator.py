"""Segmentation that separates objects which almost touch: an edge-aware comparator.

Euclidean clustering joins two points closer than its tolerance (1.25 cm),
so two boxes 5 mm apart become one cluster. Lowering the tolerance does not
help: neighbouring pixels on one tilted, noisy surface are often as far
apart as the pairs across a 5 mm slit (notebook 04 counts them). PCL's organised segmentation (OrganizedConnectedComponent-
Segmentation with its edge-aware comparators) asks more of a pair: two
neighbouring points belong to one object only if depth, surface and colour
all agree. `Comparator.agree` is that question, asked of every pair at once:

* **gap**: the two points are at most `gap` metres apart (on one surface
  facing the camera, neighbouring pixels, about 3 mm apart at 1 m, almost
  always are), or at most SPACING_RATIO (1.5) times as far apart as the
  pairs beside them on their image line (`line_spacing`): a face seen at a
  grazing angle has every pair far apart, a slit one far pair among close ones;
* **step**: neither point stands more than `step` metres *in front of* the
  other's tangent plane, on the side its normal faces. Across a box's own
  edge (a convex edge, faces at 90 degrees) each point lies behind the other's
  plane, so the edge never cuts; where a front object's edge meets the face
  of one behind it, or where two objects meet in a crease (concave), one
  point stands in front: a cut. The normals' directions alone would cut at
  every box edge; this tests the change across the pair, like the convexity
  test of PCL's LCCP;
* **colour**: two points whose colours differ by more than `colour` (CIE
  Lab distance, Delta E, a perceptual scale: about 2.3 is just noticeable)
  are cut only where the geometry hints at an edge too (farther apart than
  1.5 times the pairs beside them, or half the step in front). A printed stripe on one flat face
  never cuts the face; a change of colour at a slit between two objects does.

Where two objects touch (a slit narrower than the pixels are apart), the
gap and step tests cut most pairs across the contact, but noise lets a few
through, and one pair is enough to join two objects. `Comparator.seams`
takes those few back where the colour changes: the pairs that keep their
colour make regions, and a colour edge holds two regions together only if
at least `seam_pairs` (3) pairs across it were joined. A printed stripe is
held along its whole length; most contacts leak one or two (a contact that
leaks three or more stays one segment).

The joined pairs make a graph; its connected components (SciPy's csgraph)
are the segments. The tests cut some pairs inside an object too (sensor
noise), which leaves small islands of points: each component of fewer than
`min_points` raw points joins the larger component it touches (its nearest
pair within `tolerance`), a few rounds, as region growing would.

Two ways to find the pairs:

* `organised_segments`: an organised cloud (straight from the camera), the
  4 pixels beside each point (organised.ImageNeighbours) and normals from
  the image grid (organised.grid_normals);
* `kdtree_segments`: any cloud (a voxel grid's, a fused map), each point's
  8 nearest points within `tolerance` from a k-d tree (SciPy's cKDTree) in
  place of the pixels beside it, the spacing beside a pair being its two
  points' nearest-neighbour distances, and Open3D's normals.

What it cannot always do: two objects touching where they have a colour
in common (soap's white beside the eraser's or the glue's) and no step or
crease between them stay one segment: the seam test sees no colour edge
there. On 50 scenes of the close clutter family that left 3 of 265 objects
at least half visible without a cluster of their own (and a half-hidden
soap taken for soap2, its palette twin). The seam test is the organised
version's only: its counts were measured on the image grid, and on the
k-d tree's pairs it cut a floating view of the book in two.

Points are metres in the world frame; colours RGB in [0, 1].
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..geometry import Cloud
from ..base import WorkbookError
from ._graph import components, line_components
from ._organised import RING, ImageNeighbours, grid_normals
from .._lazy import lazy_module

o3d = lazy_module("open3d")   # loaded on first use (see _lazy.lazy_module)

SEAM_PIECE = 100           # raw points: the least a colour seam may cut off (a smaller piece is a printed patch)
SEAM_ROUNDS = 3            # rounds of such patches joining a neighbour (a count, never a time)
SPACING_RATIO = 1.5        # a pair this many times as far apart as the pairs beside it on its image line is a slit
GROW_ROUNDS = 8            # rounds of small components joining their neighbour (a count, never a time)
NORMAL_STEP = 1            # pixels: grid normals from the adjacent pixels, so they look across no slit
KDTREE_NEIGHBOURS = 8      # a point's neighbours off the image grid: its nearest points within the tolerance
KDTREE_NORMAL_NEIGHBOURS = 16   # Open3D's normals of a cloud off the grid: its nearest points within the tolerance

# sRGB (D65) to CIE XYZ, and the D65 white point (IEC 61966-2-1; CIE 15).
_SRGB_TO_XYZ = np.array([[0.4124564, 0.3575761, 0.1804375],
                         [0.2126729, 0.7151522, 0.0721750],
                         [0.0193339, 0.1191920, 0.9503041]])
_WHITE = np.array([0.95047, 1.0, 1.08883])
_CODES = np.arange(256) / 255.0
_LINEAR = np.where(_CODES > 0.04045, ((_CODES + 0.055) / 1.055) ** 2.4, _CODES / 12.92)   # sRGB's 8-bit values, linear


def lab_colours(rgb: np.ndarray) -> np.ndarray:
    """(N, 3) CIE L*a*b* (L in 0..100) of (N, 3) sRGB colours in [0, 1],
    taken at 8 bits a channel, as a camera gives them (a table lookup; at
    most 0.3 Delta E from the exact value). Equal distances in Lab look about
    equally different to a person; in RGB they do not (dark colours are crowded)."""
    codes = np.rint(np.clip(np.asarray(rgb, dtype=float), 0.0, 1.0) * 255).astype(np.intp)
    r, g, b = (_LINEAR[c] for c in np.ascontiguousarray(codes.T))
    xyz = np.empty((len(codes), 3))
    for k, (mr, mg, mb) in enumerate(_SRGB_TO_XYZ / _WHITE[:, None]):
        # Written out a channel at a time, not a matrix product: BLAS runs that on every core,
        # and on a busy machine its threads waited hundreds of milliseconds on a large frame.
        xyz[:, k] = r * mr + g * mg + b * mb
    f = np.cbrt(xyz)
    dark = xyz <= 216 / 24389                        # near black the curve is a straight line (few points)
    f[dark] = (24389 / 27 * xyz[dark] + 16) / 116
    return np.stack([116 * f[:, 1] - 16, 500 * (f[:, 0] - f[:, 1]), 200 * (f[:, 1] - f[:, 2])], axis=1)


@dataclass(frozen=True)
class Comparator:
    """When two neighbouring points belong to one object (see the module doc).

    tolerance: metres, the farthest two points of one segment may be apart
        (Euclidean clustering's tolerance; small components join across it).
    gap: metres, the farthest two neighbouring pixels may be apart.
    step: metres one point may stand in front of the other's tangent plane.
    colour: CIE Lab Delta E above which a colour change counts as an edge
        where the geometry hints at one.
    min_points: raw points; a smaller component joins the one it touches.
    seam_pairs: joined pairs across a colour edge it takes to keep two
        regions together (`seams`; 0: no such test).
    """

    tolerance: float = 0.0125
    gap: float = 0.009
    step: float = 0.0025
    colour: float = 20.0
    min_points: int = 40
    seam_pairs: int = 3

    def validate(self) -> "Comparator":
        for name in ("tolerance", "gap", "step", "colour"):
            if not getattr(self, name) > 0:
                raise WorkbookError(f"expected a positive number, got {getattr(self, name)}", field=f"segment_{name}")
        if not (isinstance(self.min_points, (int, np.integer)) and self.min_points >= 1):
            raise WorkbookError(f"expected a whole number >= 1, got {self.min_points}", field="segment_min_points")
        if not (isinstance(self.seam_pairs, (int, np.integer)) and self.seam_pairs >= 0):
            raise WorkbookError(f"expected a whole number >= 0, got {self.seam_pairs}", field="segment_seam_pairs")
        return self

    def agree(self, points, normals, lab, i, j, d, spacing=None, change=None, steps=None) -> np.ndarray:
        """(M,) True where the pair (i[m], j[m]) belongs together.

        points (N, 3) metres; normals (N, 3) unit; lab (N, 3) CIE Lab; i, j
        (M,) indices of the pairs; d (M,) their distances in metres.
        `spacing` (M,) metres: how far apart neighbours are around each pair
        (line_spacing, or the nearest neighbours off the grid); a pair up to
        SPACING_RATIO times that passes the gap test too (a surface seen at a
        grazing angle, a coarse voxel grid). `change` (M,): each pair's squared
        Lab distance, if known (colour_change). `steps` (3, M): points[j] -
        points[i] by coordinate, if known (organised.ImageNeighbours.steps)."""
        # A coordinate at a time on contiguous columns (as organised.py does): several times faster
        # than gathering (M, 3) rows.
        ahead_of_i, ahead_of_j = np.zeros(len(i)), np.zeros(len(i))
        for k, (x, nx) in enumerate(zip(_columns(points), _columns(normals))):
            step = x[j] - x[i] if steps is None else steps[k]
            ahead_of_i += step * nx[i]
            ahead_of_j -= step * nx[j]
        ahead = np.maximum(ahead_of_i, ahead_of_j)
        beside = np.zeros(len(d)) if spacing is None else SPACING_RATIO * np.asarray(spacing)
        ok = (d <= self.tolerance) & (ahead <= self.step) & ((d <= self.gap) | (d <= beside))
        hint = ok & ((ahead > self.step / 2) | (d > np.where(beside > 0, beside, self.gap / 2)))
        ask = np.flatnonzero(hint)                  # colour only decides where the geometry hints at an edge
        change = colour_change(lab, i[ask], j[ask]) if change is None else change[ask]
        ok[ask[change > self.colour ** 2]] = False
        return ok

    def seams(self, n: int, i, j, joined, lab, change=None, lines=None) -> tuple:
        """((M,) `joined` less the few pairs that leak across the line where
        two objects of different colours touch, (n,) the connected component
        of each point that those pairs make, or None where nothing changed).

        Where two objects touch (a slit narrower than the pixels are apart),
        the gap and step tests cut most pairs across the contact, but sensor
        noise lets one, two or three through, and one joined pair is enough
        to make the two objects one component. Those pairs change colour.
        So a joined pair whose colours differ by more than `colour` (Delta E)
        is an edge: the pairs that keep their colour make regions (csgraph's
        components), and two regions stay joined across such edges only if
        at least `seam_pairs` of them join the two. A printed stripe on one
        face is joined to the face along its whole length, tens of pairs;
        a contact between two objects leaks a few (measured on 50 close
        clutter scenes, contacts between two regions of at least 40 points:
        1 or 2 pairs in 16 of 21, 3 in three, 11 and 19 in two; half the
        pattern edges inside one object had 15 or more). Contacts that leak
        `seam_pairs` or more stay joined. A piece the cuts would leave with fewer
        than SEAM_PIECE points is a printed patch, not an object, and stays
        with one neighbour. 0 turns the test off. lab (N, 3) CIE Lab; i, j
        (M,) the pairs of an organised cloud (image neighbours), as for
        `agree` (the k-d tree version does not use this test: see the
        module doc); `change` as for `agree`. `lines`: the pairs' runs along
        each image direction (ImageNeighbours.lines), if known: the components
        are then found without compacting the pairs (graph.line_components)."""
        if self.seam_pairs == 0:
            return joined, None
        change = colour_change(lab, i, j) if change is None else change
        edge = joined & (change > self.colour ** 2)
        if not edge.any():
            return joined, None
        keep = joined & ~edge
        region = (components(n, i[keep], j[keep]) if lines is None
                  else line_components(n, i, j, keep, lines))
        # From here on the work is on the regions, not the points: far fewer.
        at = np.flatnonzero(edge)                               # the few edge pairs, found once
        a, b = region[i[at]], region[j[at]]
        apart = a != b
        a, b = np.minimum(a, b)[apart], np.maximum(a, b)[apart]
        count = region.max() + 1
        pairs, between = np.unique(a.astype(np.int64) * count + b, return_counts=True)   # region pairs, edges each
        a, b = pairs // count, pairs % count
        held = between >= self.seam_pairs
        piece = components(count, a[held], b[held])           # each region's piece after the cuts
        size = np.bincount(piece, np.bincount(region))          # points per piece
        # A piece the cuts would leave smaller than SEAM_PIECE points is a printed patch (a label, a
        # stripe on a face seen at a slant, whose pairs noise cut too), not an object: it stays with
        # one neighbour, a large one if it has one (the one most of its cut pairs lead to), a few
        # rounds. A large piece takes no way out, so a patch between two objects joins one of them.
        a, b, between = a[~held], b[~held], between[~held]
        for _ in range(SEAM_ROUNDS):
            p, q = np.concatenate([piece[a], piece[b]]), np.concatenate([piece[b], piece[a]])   # cut pairs, both ways
            small = size < SEAM_PIECE
            way = small[p] & (p != q)
            if not way.any():
                break
            pieces = len(size)
            code = p[way].astype(np.int64) * pieces + q[way]
            ways = np.unique(code)                                # each (piece, neighbour) once
            leading = np.bincount(np.searchsorted(ways, code), np.concatenate([between, between])[way],
                                  len(ways))                          # cut pairs
            order = np.lexsort((-leading, small[ways % pieces], ways // pieces))   # per piece: large first, most edges
            chosen = ways[order][_run_starts(ways[order] // pieces)]
            merged = _merged(pieces, chosen // pieces, chosen % pieces)   # one way out of each small piece
            piece, size = merged[piece], np.bincount(merged, size)
        whole = piece[region]                                   # the joined pairs' components, for segments
        joined = keep.copy()                                    # keep and edge are disjoint: only edges can change
        joined[at] = whole[i[at]] == whole[j[at]]
        return joined, whole

    def segments(self, n: int, i, j, d, joined, weights=None, comp=None, lines=None) -> np.ndarray:
        """(n,) component of each of n points: the joined pairs' components,
        small ones grown into the larger one they touch (see the module doc).
        `weights` (n,): the raw points each point stands for (Cloud.weights;
        None: one each), so that `min_points` counts raw points. `comp` (n,):
        the joined pairs' connected components if known (seams gives them);
        `lines` as for `seams`."""
        if comp is None:
            comp = (components(n, i[joined], j[joined]) if lines is None
                    else line_components(n, i, j, joined, lines))
        near = (d <= self.tolerance) & ~joined
        # The rounds work on the components, not the points: the pairs between two of them, both ways.
        near = np.flatnonzero(near)                       # a few thousand pairs: their indices once
        a, b, dist = comp[i[near]], comp[j[near]], d[near]
        apart = a != b
        a, b, dist = a[apart], b[apart], dist[apart]
        a, b, dist = np.concatenate([a, b]), np.concatenate([b, a]), np.concatenate([dist, dist])
        group = np.arange(comp.max() + 1 if n else 0)     # each component's segment after the rounds
        sizes = np.bincount(comp, weights)
        for _ in range(GROW_ROUNDS):
            small = sizes < self.min_points
            leaving = small[a]
            if not leaving.any():
                break
            # Each small component picks one neighbour: the nearest large one, else the nearest small one.
            order = np.flatnonzero(leaving)[np.lexsort((dist[leaving], small[b[leaving]], a[leaving]))]
            first = order[_run_starts(a[order])]
            # Every small component has one way out and a large one none, so no two large ones meet.
            merged = _merged(len(sizes), a[first], b[first])
            group, sizes = merged[group], np.bincount(merged, sizes)
            a, b = merged[a], merged[b]
            apart = a != b
            a, b, dist = a[apart], b[apart], dist[apart]
        return group[comp]


def colour_change(lab: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """(M,) the squared CIE Lab distance (Delta E squared) of each pair (i[m], j[m]) of (N, 3) `lab` colours."""
    change = np.zeros(len(i))
    for c in _columns(lab):
        step = c[j] - c[i]
        change += step * step
    return change


def _columns(values: np.ndarray) -> np.ndarray:
    """(3, N) contiguous columns of (N, 3) `values` (no copy if they are a transposed (3, N) array)."""
    return np.ascontiguousarray(np.asarray(values, dtype=float).T)


def _run_starts(keys: np.ndarray) -> np.ndarray:
    """(M,) True where a run of equal values of (M,) `keys` begins (the first is always True).
    np.concatenate, not np.r_: that one parses its arguments in Python, tens of microseconds a call."""
    return np.concatenate([[True], keys[1:] != keys[:-1]])


def _merged(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n,) int64 the components of n pieces or components that each take at
    most one way out (a[m] to b[m]): the rounds' merge. csgraph's search
    (graph.components), now without its checks, is about twice as fast here
    as following the ways out by doubling, which this replaced (the same
    numbering: each component's lowest node first)."""
    return components(n, a, b).astype(np.int64)


def organised_segments(cloud: Cloud, comparator: Comparator | None = None,
                       neighbours: ImageNeighbours | None = None) -> np.ndarray:
    """(N,) the segment of each point of an organised `cloud` (its viewpoint
    set, to face the normals), numbered from 0, unfiltered; `neighbours`
    made from `cloud` (organised.ImageNeighbours) are used if given, points
    they dropped being segments of their own."""
    t = (comparator or Comparator()).validate()
    n = len(cloud)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    neighbours = (neighbours.check(cloud) if neighbours is not None else ImageNeighbours(cloud, NORMAL_STEP))
    i, j, d = neighbours.pairs
    normals = grid_normals(cloud, NORMAL_STEP, t.tolerance, neighbours=neighbours, which=slice(None))
    lab = lab_colours(cloud.colors)
    points = neighbours.columns.T              # cloud.points, as the contiguous columns agree reads
    change = colour_change(lab, i, j) if t.seam_pairs else None   # both tests ask it of the pairs: once
    joined = t.agree(points, normals, lab, i, j, d, spacing=line_spacing(neighbours), change=change,
                     steps=neighbours.steps)
    joined, comp = t.seams(n, i, j, joined, lab, change, neighbours.lines)
    return t.segments(n, i, j, d, joined, comp=comp, lines=neighbours.lines)


def line_spacing(neighbours: ImageNeighbours) -> np.ndarray:
    """(M,) for each image pair (i, j) of `neighbours.pairs`, the smaller of
    the distances (metres) of the pairs just before and just after it along
    the same image line (0 where neither exists): how far apart neighbouring
    pixels are on the surfaces on either side. On a surface seen at a
    grazing angle every pair is far apart, at a slit only the pair across it."""
    grid, (i, j, d) = neighbours.grid, neighbours.pairs
    out = np.zeros(len(i))
    for (drow, dcol), line in zip(RING, neighbours.lines):   # the pairs along each image direction
        offset = grid.offset(drow, dcol)
        ahead = np.full(len(neighbours) + 1, np.inf)       # each point's distance to the next one (inf: none)
        ahead[i[line]] = d[line]
        before = ahead[grid.index[grid.at[i[line]] - offset]]   # index -1 (no point) reads the last: inf
        spacing = np.minimum(before, ahead[j[line]])
        out[line] = np.where(np.isfinite(spacing), spacing, 0.0)
    return out


def kdtree_segments(cloud: Cloud, comparator: Comparator | None = None) -> np.ndarray:
    """(N,) the segment of each point of any `cloud` (a voxel grid's, a
    fused map), numbered from 0, unfiltered. A point's neighbours are its
    KDTREE_NEIGHBOURS nearest points within the tolerance (SciPy's cKDTree),
    the k-d tree's stand-in for the pixels beside it; the gap test lets a
    pair be SPACING_RATIO times as far apart as the nearer neighbours of its
    two points are (the cloud's own spacing there). Normals: Open3D's of
    these points (kdtree_normals), never `cloud.normals`: after a voxel grid
    those are each cube's first raw point's (the features'), which do not
    describe the cube's mean point and cut a floating snacks box into 7."""
    t = (comparator or Comparator()).validate()
    n = len(cloud)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    k = min(KDTREE_NEIGHBOURS, n - 1)
    if k < 1:
        return np.zeros(n, dtype=np.int64)
    dist, index = cKDTree(cloud.points).query(cloud.points, k + 1, distance_upper_bound=t.tolerance)
    dist, index = dist[:, 1:].reshape(n, k), index[:, 1:].reshape(n, k)   # the first is the point itself
    found = np.isfinite(dist)
    i, j, d = np.repeat(np.arange(n), k)[found.ravel()], index[found], dist[found]
    nearest = np.where(found[:, 0], dist[:, 0], 0.0)
    normals = kdtree_normals(cloud, t.tolerance)   # not cloud.normals: the features' are a raw point's, not the cloud's
    joined = t.agree(cloud.points, normals, lab_colours(cloud.colors), i, j, d,
                     spacing=np.maximum(nearest[i], nearest[j]))
    return t.segments(n, i, j, d, joined, cloud.weights)


def kdtree_normals(cloud: Cloud, radius: float) -> np.ndarray:
    """(N, 3) unit normals of any cloud (Open3D: the plane of each point's
    nearest points within `radius` metres), facing `cloud.viewpoint` (or up,
    +z, without one: right for tops, not for sides, so the pipeline does not
    segment such a cloud with the comparator)."""
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cloud.points))
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=float(radius),
                                                              max_nn=KDTREE_NORMAL_NEIGHBOURS))
    if cloud.viewpoint is not None:
        pcd.orient_normals_towards_camera_location(np.asarray(cloud.viewpoint, dtype=float))
    else:
        pcd.orient_normals_to_align_with_direction(np.array([0.0, 0.0, 1.0]))
    return np.asarray(pcd.normals)
