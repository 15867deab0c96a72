"""Stage 5: describe a cluster by numbers a classifier can compare.

A feature vector is the concatenation of

* a **colour histogram**: for each of the three channels (HSV by default,
  RGB for comparison), a histogram of `colour_bins` bins over
  `colour_range`;
* a **surface-normal histogram**: for each of the x, y and z components of
  the unit normals, a histogram of `normal_bins` bins over `normal_range`
  (default [-1, 1]). With `normal_method='grid'` (the default) the normals
  come from the organised image (organised.grid_normals: the points
  `normal_step` pixels away along its rows and columns, within
  `normal_radius` metres): `GridNormals`, the features' stage of the
  pipeline (`perceive(cloud, params, GridNormals(config))`), estimates one
  for each point of a cluster, at the raw point its voxel keeps
  (`Cloud.normals`). A cluster without normals, and `normal_method='pca'`,
  get Open3D's (`estimate_normals`: the plane through the neighbours within
  `normal_radius` metres, at most `normal_max_nn` of them, the original's
  way). Normals face the camera. With `normal_frame='view'` (the default) they are
  first turned about the vertical so that x points from the camera towards
  the cluster: a box seen from the robot's side then gives the histogram it
  gives seen from the front, as it should when the robot turns on its base.
  `'world'` keeps the world frame (the original's way);
* optionally the cluster's **extents**: the sorted side lengths (metres) of
  its box along the points' principal axes.

Each histogram is normalised to sum to 1, so the point count does not
matter. `features_of` does all the clusters of a frame at once (one
histogram count, one batch of 3 x 3 eigenproblems for the boxes);
`FeatureConfig` holds every parameter and its `key()` names it, so a saved
model can refuse features made differently.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from ..geometry import Cloud, all_finite
from ._clustering import centroids
from ..base import WorkbookError
from ._neighbourhood import Neighbourhood
from ._organised import grid_normals, is_organised
from .._lazy import lazy_module

o3d = lazy_module("open3d")   # loaded on first use (see _lazy.lazy_module)

FEATURES_VERSION = 2  # bump when the feature code changes what it computes


@dataclass(frozen=True)
class FeatureConfig:
    """colour_space: 'hsv' or 'rgb'. colour_bins: bins per channel (count).
    colour_range: (low, high) of every channel, in [0, 1] units.
    normal_bins: bins per normal component (count). normal_range: (low,
    high) of every component, in [-1, 1]. normal_method: 'grid' (from the
    organised image) or 'pca' (Open3D). normal_step: pixels to the grid's
    neighbours (count). normal_radius: metres (the farthest grid neighbour;
    PCA's search radius). normal_max_nn: PCA's neighbours at most (count).
    normal_frame: 'view' (x from the camera towards the cluster, z up) or
    'world'. extents: add the 3 sorted principal-axis box side lengths
    (metres)."""

    colour_space: str = "hsv"
    colour_bins: int = 32
    colour_range: tuple = (0.0, 1.0)
    normal_bins: int = 16
    normal_range: tuple = (-1.0, 1.0)
    normal_method: str = "grid"
    normal_step: int = 2
    normal_radius: float = 0.02
    normal_max_nn: int = 30
    normal_frame: str = "view"
    extents: bool = True

    def validate(self) -> "FeatureConfig":
        if self.normal_frame not in ("view", "world"):
            raise WorkbookError(f"expected view or world, got {self.normal_frame!r}", field="normal_frame")
        if self.normal_method not in ("grid", "pca"):
            raise WorkbookError(f"expected grid or pca, got {self.normal_method!r}", field="normal_method")
        if self.colour_space not in ("hsv", "rgb"):
            raise WorkbookError(f"expected hsv or rgb, got {self.colour_space!r}", field="colour_space")
        for name in ("colour_bins", "normal_bins", "normal_max_nn", "normal_step"):
            value = getattr(self, name)
            if not (isinstance(value, (int, np.integer)) and value >= 1):
                raise WorkbookError(f"expected a whole number >= 1, got {value!r}", field=name)
        low, high = self.colour_range
        if not 0.0 <= low < high <= 1.0:
            raise WorkbookError(f"expected 0 <= low < high <= 1, got {self.colour_range}", field="colour_range")
        low, high = self.normal_range
        if not -1.0 <= low < high <= 1.0:
            raise WorkbookError(f"expected -1 <= low < high <= 1, got {self.normal_range}", field="normal_range")
        if not self.normal_radius > 0:
            raise WorkbookError(f"expected a positive radius in metres, got {self.normal_radius}",
                                field="normal_radius")
        return self

    @property
    def size(self) -> int:
        """Length of the feature vector."""
        return 3 * self.colour_bins + 3 * self.normal_bins + (3 if self.extents else 0)

    def as_dict(self) -> dict:
        d = asdict(self)
        d["colour_range"] = list(self.colour_range)
        d["normal_range"] = list(self.normal_range)
        d["version"] = FEATURES_VERSION
        return d

    def normals_key(self) -> dict:
        """The part of the configuration that makes the normals (for its method)."""
        used = ("normal_step", "normal_radius") if self.normal_method == "grid" else ("normal_radius", "normal_max_nn")
        return {"normal_method": self.normal_method, **{name: getattr(self, name) for name in used}}

    def key(self) -> str:
        """A short hash of the configuration and the feature code's version."""
        return hashlib.sha256(json.dumps(self.as_dict(), sort_keys=True).encode()).hexdigest()[:12]


@dataclass(frozen=True)
class GridNormals:
    """The features' normals as a stage of the pipeline, after the voxel
    grid: `perception.perceive(cloud, params, GridNormals(config))`.

    Each point in play gets the grid normal (organised.grid_normals, with
    `config.normal_step` and `config.normal_radius`) of the raw point it
    keeps the pixel of (its voxel's first raw point), from the image
    neighbours the pipeline found already (neighbourhood.Neighbourhood,
    the outlier filter's rejects dropped): the same as estimating every raw
    point's normal before the voxel grid and keeping the first, for a
    quarter of the work. Unit vectors, world frame, facing the camera."""

    config: FeatureConfig = field(default_factory=FeatureConfig)

    def applies(self, work: Neighbourhood) -> bool:
        """True if the configuration asks for grid normals and the raw points
        are an organised cloud with a viewpoint and no normals yet."""
        raw = work.raw
        return (self.config.normal_method == "grid" and raw.normals is None and raw.viewpoint is not None
                and is_organised(raw))

    def __call__(self, work: Neighbourhood) -> Neighbourhood:
        """`work` with its cloud's (M, 3) normals set (a new cloud)."""
        step, radius = self.config.normal_step, self.config.normal_radius
        neighbours = work.image_neighbours(step)
        which = neighbours.grid.points_at(work.cloud.pixels)
        normals = grid_normals(neighbours.cloud, step, radius, neighbours, which)
        return work.but(source=replace(work.cloud, normals=normals), index=None, neighbours=neighbours)


def _check(counts: np.ndarray, points: np.ndarray, colors: np.ndarray):
    """Refuse clusters (of `counts` points each; their points and colours
    together) that are too small or hold NaN or infinite values."""
    if counts.min() < 3:
        raise WorkbookError(f"a cluster needs at least 3 points for features, this one has {counts.min()}",
                            field="cluster")
    if not all_finite(colors):
        raise WorkbookError("the cluster's colours contain NaN or infinite values: expected RGB in [0, 1]",
                            field="colors")
    if not all_finite(points):
        raise WorkbookError("the cluster's points contain NaN or infinite values", field="points")


def channel_histograms(values: np.ndarray, bins: int, value_range) -> np.ndarray:
    """(3 * bins,) the histograms of the three columns of (N, 3) `values`,
    each normalised to sum to 1, concatenated. Values outside the range are
    clipped into the end bins."""
    values = np.asarray(values, dtype=float)
    return _batched_histograms(values, np.zeros(len(values), dtype=np.int64), np.array([len(values)]), bins,
                               value_range)[0]


def colour_histogram(colors: np.ndarray, bins: int = 32, space: str = "hsv", value_range=(0.0, 1.0)) -> np.ndarray:
    """(3 * bins,) histogram of (N, 3) RGB colours in [0, 1], in `space`."""
    return channel_histograms(_colour_values(colors, space), bins, value_range)


def _colour_values(colors, space: str) -> np.ndarray:
    """(N, 3) RGB colours clipped to [0, 1], in `space` ('hsv' or 'rgb')."""
    colors = np.clip(np.asarray(colors, dtype=float), 0.0, 1.0)
    return rgb_to_hsv(colors) if space == "hsv" else colors


def rgb_to_hsv(colors: np.ndarray) -> np.ndarray:
    """(N, 3) HSV, each in [0, 1], of (N, 3) RGB colours in [0, 1] (the
    features clip them first; unlike matplotlib's, this one does not check
    the range), in double precision: the values of matplotlib's
    `matplotlib.colors.rgb_to_hsv` on the same array, bit for bit (a test
    compares them), computed a column at a time. Matplotlib's takes its maxima over
    the last axis of the (N, 3) array and fills the hue through boolean masks
    of rows, and was 0.7 ms of a 15 ms frame here; this is about six times
    faster. As in matplotlib's, where two channels tie for the largest, blue
    wins over green and green over red."""
    r, g, b = (np.ascontiguousarray(colors[:, a], dtype=float) for a in range(3))
    v = np.maximum(np.maximum(r, g), b)
    delta = v - np.minimum(np.minimum(r, g), b)
    out = np.zeros((3, len(v)))
    np.divide(delta, v, out=out[1], where=v > 0)                 # saturation; 0 for black
    coloured = delta > 0                                          # grey has hue 0
    spread = np.where(coloured, delta, 1.0)
    hue = out[0]
    for channel, sextant, a, c in ((r, 0.0, g, b), (g, 2.0, b, r), (b, 4.0, r, g)):
        largest = (channel == v) & coloured
        hue[largest] = (sextant + (a - c) / spread)[largest]
    hue /= 6.0
    np.mod(hue, 1.0, out=hue)
    out[2] = v
    return out.T


def estimate_normals(points: np.ndarray, radius: float, max_nn: int = 30, viewpoint=None) -> np.ndarray:
    """(N, 3) unit surface normals of (N, 3) points (metres) from Open3D,
    turned to face `viewpoint` (3,) if given."""
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, dtype=float)))
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=float(radius), max_nn=int(max_nn)))
    if viewpoint is not None:
        pcd.orient_normals_towards_camera_location(np.asarray(viewpoint, dtype=float))
    return np.asarray(pcd.normals)


def view_frame_normals(normals: np.ndarray, points: np.ndarray, viewpoint) -> np.ndarray:
    """(N, 3) `normals` turned about the world's z axis so that the horizontal
    direction from `viewpoint` (3,) to the centroid of (N, 3) `points` is +x."""
    angle = _bearing(np.asarray(points, dtype=float).mean(axis=0), viewpoint)
    return _turn_about_z(np.asarray(normals, dtype=float), np.cos(angle), np.sin(angle))


def _bearing(centre, viewpoint) -> float:
    """The angle about z of the direction from `viewpoint` (3,) to `centre` (3,) (rad)."""
    d = np.asarray(centre, dtype=float) - np.asarray(viewpoint, dtype=float)
    return float(np.arctan2(d[1], d[0]))


def _turn_about_z(normals, cos, sin) -> np.ndarray:
    """(N, 3) normals turned about z by minus the angle whose cosine and sine are given (scalars or (N,))."""
    return np.stack([cos * normals[:, 0] + sin * normals[:, 1], -sin * normals[:, 0] + cos * normals[:, 1],
                     normals[:, 2]], axis=1)


def normal_histogram(normals: np.ndarray, bins: int = 16, value_range=(-1.0, 1.0)) -> np.ndarray:
    """(3 * bins,) histogram of the x, y, z components of (N, 3) unit normals
    over `value_range` (default [-1, 1])."""
    return channel_histograms(np.asarray(normals, dtype=float), bins, value_range)


def extents(points: np.ndarray) -> np.ndarray:
    """(3,) side lengths of the box of (N, 3) points along their principal
    axes, longest first, metres."""
    points = np.asarray(points, dtype=float)
    return box_extents(points, np.zeros(len(points), dtype=np.int64), 1)[0]


def box_extents(points: np.ndarray, owner: np.ndarray, k: int, centres: np.ndarray | None = None) -> np.ndarray:
    """(k, 3) the same for k clusters at once: (N, 3) points, owner (N,) the
    cluster 0..k-1 of each point, each cluster's points contiguous;
    `centres` (k, 3) their mean points, if known."""
    counts = np.bincount(owner, minlength=k)
    centres = centroids(points, owner) if centres is None else centres
    centred = [points[:, a] - centres[owner, a] for a in range(3)]   # by column: contiguous arrays
    cov = np.empty((k, 3, 3))
    for a in range(3):
        for b in range(a, 3):
            cov[:, a, b] = cov[:, b, a] = np.bincount(owner, centred[a] * centred[b], minlength=k)
    axes = np.linalg.eigh(cov)[1]                                    # (k, 3, 3): columns each cluster's axes
    along = np.stack([centred[0] * axes[owner, 0, j] + centred[1] * axes[owner, 1, j]
                      + centred[2] * axes[owner, 2, j] for j in range(3)])   # (3, N): each point on its axes
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    sides = np.maximum.reduceat(along, starts, axis=1) - np.minimum.reduceat(along, starts, axis=1)
    return -np.sort(-sides.T, axis=1)


def cluster_normals(cloud: Cloud, config: FeatureConfig) -> np.ndarray:
    """(N, 3) the normals a cluster's features use: the ones it carries (from
    perception's grid), else Open3D's (see the module doc)."""
    if config.normal_method == "grid" and cloud.normals is not None:
        return cloud.normals
    return estimate_normals(cloud.points, config.normal_radius, config.normal_max_nn, cloud.viewpoint)


def cluster_features(cloud: Cloud, config: FeatureConfig | None = None, normals: np.ndarray | None = None) -> np.ndarray:
    """(config.size,) feature vector of one cluster (see the module doc).
    `normals` (N, 3), if given, are used instead of the cluster's."""
    return features_of([cloud], config, None if normals is None else [normals])[0]


def _batched_histograms(values: np.ndarray, owner: np.ndarray, counts: np.ndarray, bins: int,
                        value_range) -> np.ndarray:
    """(k, 3 * bins): channel_histograms of each cluster's rows of (N, 3) `values`."""
    low, high = value_range
    k = len(counts)
    base = owner * (3 * bins)
    flat = np.empty((3, len(values)), dtype=np.int64)   # each value's bin among all k * 3 * bins, by channel
    for a in range(3):
        scaled = (np.clip(values[:, a], low, high) - low) / (high - low)
        np.minimum((scaled * bins).astype(np.int64), bins - 1, out=flat[a])
        flat[a] += base + a * bins
    return np.bincount(flat.ravel(), minlength=k * 3 * bins).reshape(k, 3 * bins) / counts[:, None]


def features_of(clusters, config: FeatureConfig | None = None, normals=None) -> np.ndarray:
    """(K, config.size) features of a list of clusters, all at once.
    `normals`: a list of (N_k, 3) arrays to use instead of the clusters' own."""
    config = (config or FeatureConfig()).validate()
    if not clusters:
        return np.zeros((0, config.size))
    k = len(clusters)
    counts = np.array([len(c) for c in clusters])
    owner = np.repeat(np.arange(k), counts)
    points = np.concatenate([c.points for c in clusters])
    colors = np.concatenate([c.colors for c in clusters])
    _check(counts, points, colors)
    colors = _colour_values(colors, config.colour_space)
    parts = [_batched_histograms(colors, owner, counts, config.colour_bins, config.colour_range)]
    normals = [cluster_normals(c, config) for c in clusters] if normals is None else list(normals)
    if [len(n) for n in normals] != counts.tolist():
        raise WorkbookError(f"expected one normal per point of each cluster ({counts.tolist()}), got "
                            f"{[len(n) for n in normals]}", field="normals")
    normals = np.concatenate([np.asarray(n, dtype=float) for n in normals])
    centres = centroids(points, owner)                                # (k, 3) each cluster's mean point
    if config.normal_frame == "view":
        # Each cluster's normals as view_frame_normals turns them (no viewpoint: left as they are).
        angle = np.array([_bearing(centre, c.viewpoint) if c.viewpoint is not None else 0.0
                          for centre, c in zip(centres, clusters)])
        normals = _turn_about_z(normals, np.cos(angle)[owner], np.sin(angle)[owner])
    parts.append(_batched_histograms(normals, owner, counts, config.normal_bins, config.normal_range))
    if config.extents:
        parts.append(box_extents(points, owner, k, centres))
    return np.concatenate(parts, axis=1)
