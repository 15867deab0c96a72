"""The coloured point cloud that flows through every later stage.

A `Cloud` holds parallel arrays:

* ``points``  (N, 3) float64, metres, world frame;
* ``colors``  (N, 3) float64, RGB in [0, 1];
* ``labels``  (N,) int32, the ground-truth object of each point, as an index
  into ``names``; `BACKGROUND` (-1) for the table, floor, boxes and robot,
  `NOISE` (-2) for speckle outliers. Kept for grading only: the perception
  pipeline never looks at it;
* ``pixels``  (N,) int64, the flat index (row * width + column) of the image
  pixel each point came from, so the organised image structure stays
  available; -1 for points that did not come from an image;
* ``weights`` (N,) float64, how many raw points each point stands for: 1
  for a camera point, the number of points merged into it after a voxel
  grid, so that centroids stay those of the raw points;
* ``viewpoint`` (3,) metres, world frame: where the camera was (for
  orienting surface normals towards it), or None;
* ``normals`` (N, 3) unit surface normals, world frame, if they have been
  estimated (the capture stores them), else None.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import WorkbookError
from .yamlio import atomic_write

def all_finite(values: np.ndarray) -> bool:
    """True if no value of the array is NaN or infinite. The usual case costs
    one sum (a NaN or an infinity makes the sum one); only when the sum is
    not finite, which an overflow of huge finite values also gives, is each
    value looked at."""
    with np.errstate(over="ignore", invalid="ignore"):
        return bool(np.isfinite(values.sum()) or np.isfinite(values).all())


BACKGROUND = -1
NOISE = -2
CLOUD_FORMATS = (".pcd", ".ply")


@dataclass
class Cloud:
    points: np.ndarray
    colors: np.ndarray
    labels: np.ndarray | None = None
    pixels: np.ndarray | None = None
    names: list = field(default_factory=list)
    image_shape: tuple | None = None
    weights: np.ndarray | None = None
    viewpoint: np.ndarray | None = None
    normals: np.ndarray | None = None

    def __post_init__(self):
        self.points = np.asarray(self.points, dtype=np.float64).reshape(-1, 3)
        n = len(self.points)
        self.colors = np.asarray(self.colors, dtype=np.float64).reshape(-1, 3)
        if len(self.colors) != n:
            raise WorkbookError(f"colors has {len(self.colors)} rows, points has {n}", field="colors")
        self.labels = (np.full(n, BACKGROUND, np.int32) if self.labels is None
                       else np.asarray(self.labels, dtype=np.int32))
        self.pixels = (np.full(n, -1, np.int64) if self.pixels is None
                       else np.asarray(self.pixels, dtype=np.int64))
        self.weights = (np.ones(n) if self.weights is None else np.asarray(self.weights, dtype=np.float64))
        if self.normals is not None:
            self.normals = np.asarray(self.normals, dtype=np.float64).reshape(-1, 3)
        if len(self.labels) != n or len(self.pixels) != n or len(self.weights) != n or (
                self.normals is not None and len(self.normals) != n):
            raise WorkbookError("labels, pixels, weights and normals must have one entry per point", field="labels")

    def __len__(self) -> int:
        return len(self.points)

    def select(self, index) -> "Cloud":
        """The sub-cloud at a boolean mask or integer indices (copies), or a
        slice (views into this cloud's arrays, no copy)."""
        if isinstance(index, slice):
            return Cloud(self.points[index], self.colors[index], self.labels[index], self.pixels[index],
                         list(self.names), self.image_shape, self.weights[index], self.viewpoint,
                         None if self.normals is None else self.normals[index])
        index = np.asarray(index)
        if index.dtype == bool:
            index = np.flatnonzero(index)
        # np.take along axis 0 is several times faster than fancy indexing here.
        return Cloud(np.take(self.points, index, axis=0), np.take(self.colors, index, axis=0),
                     np.take(self.labels, index), np.take(self.pixels, index), list(self.names),
                     self.image_shape, np.take(self.weights, index), self.viewpoint,
                     None if self.normals is None else np.take(self.normals, index, axis=0))

    def centroid(self) -> np.ndarray:
        """(3,) weighted mean point: the mean of the raw points it stands for."""
        return np.average(self.points, axis=0, weights=self.weights)

    def of_object(self, name: str) -> "Cloud":
        """The points whose ground-truth label is object `name`."""
        return self.select(self.labels == self.names.index(name))

    def centre_of(self, name: str) -> np.ndarray:
        """(3,) mean of the points whose ground truth is object `name` (the
        centre of its visible points, for grading)."""
        return np.average(self.points[self.labels == self.names.index(name)], axis=0,
                          weights=self.weights[self.labels == self.names.index(name)])

    def label_counts(self) -> dict:
        """name -> number of points labelled with that object (0 if unseen)."""
        counts = np.bincount(self.labels[self.labels >= 0], minlength=len(self.names))
        return {name: int(c) for name, c in zip(self.names, counts)}

    def to_open3d(self):
        import open3d as o3d
        pcd = o3d.geometry.PointCloud()
        pcd.points = o3d.utility.Vector3dVector(self.points)
        pcd.colors = o3d.utility.Vector3dVector(self.colors)
        return pcd

    @classmethod
    def from_open3d(cls, pcd) -> "Cloud":
        points = np.asarray(pcd.points)
        colors = np.asarray(pcd.colors) if pcd.has_colors() else np.full_like(points, 0.5)
        return cls(points, colors)

    def save(self, path) -> Path:
        """Write PCD or PLY (by the file's ending), atomically. Points and
        colours only: the ground-truth labels do not travel in these formats."""
        import open3d as o3d
        path = _cloud_path(path)
        pcd = self.to_open3d()

        def write(tmp):
            if not o3d.io.write_point_cloud(tmp, pcd, write_ascii=False, compressed=False):
                raise WorkbookError("Open3D could not write the cloud", file=path)
        return atomic_write(path, write)


def _cloud_path(path) -> Path:
    path = Path(path)
    if path.suffix.lower() not in CLOUD_FORMATS:
        raise WorkbookError(f"expected a file ending in .pcd or .ply, got {path.name!r}", file=path)
    return path


def load_cloud(path) -> Cloud:
    """Read a PCD or PLY file into a Cloud (points and colours)."""
    import open3d as o3d
    path = _cloud_path(path)
    if not path.is_file():
        raise WorkbookError("file not found", file=path)
    pcd = o3d.io.read_point_cloud(str(path))
    if len(pcd.points) == 0:
        raise WorkbookError("no points could be read", file=path)
    return Cloud.from_open3d(pcd)
