"""Stage 5: describe a cluster by numbers a classifier can compare.

A feature vector is the concatenation of

* a **colour histogram**: for each of the three channels (HSV by default,
  RGB for comparison), a histogram of `colour_bins` bins over
  `colour_range`;
* a **surface-normal histogram**: for each of the x, y and z components of
  the unit normals, a histogram of `normal_bins` bins over `normal_range`
  (default [-1, 1]). Normals come from Open3D (`estimate_normals`, a sphere of
  `normal_radius` metres holding at most `normal_max_nn` neighbours), turned
  to face the camera. With `normal_frame='view'` (the default) they are
  first turned about the vertical so that x points from the camera towards
  the cluster: a box seen from the robot's side then gives the histogram it
  gives seen from the front, as it should when the robot turns on its base.
  `'world'` keeps the world frame (the original's way);
* optionally the cluster's **extents**: the sorted side lengths (metres) of
  its oriented bounding box (Open3D).

Each histogram is normalised to sum to 1, so the point count does not
matter. Everything is vectorised; `FeatureConfig` holds every parameter and
its `key()` names it, so a saved model can refuse features made differently.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass

import numpy as np
import open3d as o3d
from matplotlib.colors import rgb_to_hsv

from .cloud import Cloud
from .errors import WorkbookError

FEATURES_VERSION = 1  # bump when the feature code changes what it computes


@dataclass(frozen=True)
class FeatureConfig:
    """colour_space: 'hsv' or 'rgb'. colour_bins: bins per channel (count).
    colour_range: (low, high) of every channel, in [0, 1] units.
    normal_bins: bins per normal component (count). normal_range: (low,
    high) of every component, in [-1, 1]. normal_radius: metres.
    normal_max_nn: neighbours at most (count). normal_frame: 'view' (x from
    the camera towards the cluster, z up) or 'world'. extents: add the 3
    sorted oriented-bounding-box side lengths (metres)."""

    colour_space: str = "hsv"
    colour_bins: int = 32
    colour_range: tuple = (0.0, 1.0)
    normal_bins: int = 16
    normal_range: tuple = (-1.0, 1.0)
    normal_radius: float = 0.02
    normal_max_nn: int = 30
    normal_frame: str = "view"
    extents: bool = True

    def validate(self) -> "FeatureConfig":
        if self.normal_frame not in ("view", "world"):
            raise WorkbookError(f"expected view or world, got {self.normal_frame!r}", field="normal_frame")
        if self.colour_space not in ("hsv", "rgb"):
            raise WorkbookError(f"expected hsv or rgb, got {self.colour_space!r}", field="colour_space")
        for name in ("colour_bins", "normal_bins", "normal_max_nn"):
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

    def key(self) -> str:
        """A short hash of the configuration and the feature code's version."""
        return hashlib.sha256(json.dumps(self.as_dict(), sort_keys=True).encode()).hexdigest()[:12]


def _check(cloud: Cloud):
    if len(cloud) < 3:
        raise WorkbookError(f"a cluster needs at least 3 points for features, this one has {len(cloud)}",
                            field="cluster")
    if not np.isfinite(cloud.colors).all():
        raise WorkbookError("the cluster's colours contain NaN or infinite values: expected RGB in [0, 1]",
                            field="colors")
    if not np.isfinite(cloud.points).all():
        raise WorkbookError("the cluster's points contain NaN or infinite values", field="points")


def channel_histograms(values: np.ndarray, bins: int, value_range) -> np.ndarray:
    """(3 * bins,) the histograms of the three columns of (N, 3) `values`,
    each normalised to sum to 1, concatenated. Values outside the range are
    clipped into the end bins."""
    low, high = value_range
    scaled = (np.clip(values, low, high) - low) / (high - low)
    index = np.minimum((scaled * bins).astype(np.int64), bins - 1)  # (N, 3) bin of each value
    flat = (index + np.arange(3) * bins).ravel()                    # one bincount for all three
    counts = np.bincount(flat, minlength=3 * bins).astype(float)
    return counts / len(values)


def colour_histogram(colors: np.ndarray, bins: int = 32, space: str = "hsv", value_range=(0.0, 1.0)) -> np.ndarray:
    """(3 * bins,) histogram of (N, 3) RGB colours in [0, 1], in `space`."""
    colors = np.clip(np.asarray(colors, dtype=float), 0.0, 1.0)
    values = rgb_to_hsv(colors) if space == "hsv" else colors
    return channel_histograms(values, bins, value_range)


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
    d = np.asarray(points, dtype=float).mean(axis=0) - np.asarray(viewpoint, dtype=float)
    angle = np.arctan2(d[1], d[0])
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])   # rotation by -angle
    return np.asarray(normals, dtype=float) @ R.T


def normal_histogram(normals: np.ndarray, bins: int = 16, value_range=(-1.0, 1.0)) -> np.ndarray:
    """(3 * bins,) histogram of the x, y, z components of (N, 3) unit normals
    over `value_range` (default [-1, 1])."""
    return channel_histograms(np.asarray(normals, dtype=float), bins, value_range)


def extents(points: np.ndarray) -> np.ndarray:
    """(3,) side lengths of the oriented bounding box of (N, 3) points (Open3D's,
    from the points' principal axes), longest first, metres."""
    points = np.asarray(points, dtype=float)
    if len(points) < 4 or np.linalg.matrix_rank(points - points.mean(axis=0)) < 3:
        return np.sort(np.ptp(points, axis=0))[::-1]  # flat or in a line: no 3D box
    box = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points)).get_oriented_bounding_box()
    return np.sort(np.asarray(box.extent))[::-1]


def cluster_features(cloud: Cloud, config: FeatureConfig | None = None, normals: np.ndarray | None = None) -> np.ndarray:
    """(config.size,) feature vector of one cluster (see the module doc).
    `normals` (N, 3), if given, are used instead of estimating them."""
    config = (config or FeatureConfig()).validate()
    _check(cloud)
    if normals is None:
        normals = estimate_normals(cloud.points, config.normal_radius, config.normal_max_nn, cloud.viewpoint)
    if config.normal_frame == "view" and cloud.viewpoint is not None:
        normals = view_frame_normals(normals, cloud.points, cloud.viewpoint)
    parts = [colour_histogram(cloud.colors, config.colour_bins, config.colour_space, config.colour_range),
             normal_histogram(normals, config.normal_bins, config.normal_range)]
    if config.extents:
        parts.append(extents(cloud.points))
    return np.concatenate(parts)


def features_of(clusters, config: FeatureConfig | None = None) -> np.ndarray:
    """(K, config.size) features of a list of clusters."""
    config = (config or FeatureConfig()).validate()
    if not clusters:
        return np.zeros((0, config.size))
    return np.stack([cluster_features(c, config) for c in clusters])
