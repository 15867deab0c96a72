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

from ..base import WorkbookError, excerpt, atomic_write, read_bytes, regular_file
from .._lazy import lazy_module

o3d = lazy_module("open3d")   # loaded on first use (see _lazy.lazy_module)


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
        """This cloud's points and colours as an Open3D PointCloud."""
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


MAX_CLOUD_BYTES = 2_000_000_000
MAX_CLOUD_POINTS = 50_000_000
_PCD_TYPES = ("ascii", "binary", "binary_compressed")
_PLY_SIZES = {"char": 1, "uchar": 1, "int8": 1, "uint8": 1, "short": 2, "ushort": 2, "int16": 2, "uint16": 2,
              "int": 4, "uint": 4, "int32": 4, "uint32": 4, "float": 4, "float32": 4, "double": 8, "float64": 8}


def _header_int(path, field, text) -> int:
    if not (text.isdigit() and len(text) <= 12):
        raise WorkbookError(f"expected a whole number, got {excerpt(text)}", file=path, field=field)
    return int(text)


def _check_pcd_header(path: Path, head: bytes, size: int) -> None:
    """Refuse a PCD header that asks for more points than the file can hold."""
    lines, offset = {}, 0
    for raw in head.split(b"\n"):
        offset += len(raw) + 1
        line = raw.decode("ascii", "replace").strip()
        if not line or line.startswith("#"):
            continue
        key, _, rest = line.partition(" ")
        lines[key.upper()] = rest.split()
        if key.upper() == "DATA":
            break
    else:
        raise WorkbookError("not a PCD file: no DATA line in its header", file=path)
    fields = lines.get("FIELDS") or []
    sizes = [_header_int(path, "SIZE", v) for v in lines.get("SIZE", [])]
    counts = [_header_int(path, "COUNT", v) for v in lines.get("COUNT", ["1"] * len(sizes))]
    if not fields or len(sizes) != len(fields) or len(counts) != len(fields) or not all(1 <= n <= 8 for n in sizes):
        raise WorkbookError("expected FIELDS, SIZE (1 to 8 bytes) and COUNT of one length", file=path, field="SIZE")
    points = _header_int(path, "POINTS", (lines.get("POINTS") or ["?"])[0])
    width = _header_int(path, "WIDTH", (lines.get("WIDTH") or [str(points)])[0])
    height = _header_int(path, "HEIGHT", (lines.get("HEIGHT") or ["1"])[0])
    data = (lines.get("DATA") or ["?"])[0].lower()
    if data not in _PCD_TYPES:
        raise WorkbookError(f"expected ascii, binary or binary_compressed, got {excerpt(data)}", file=path, field="DATA")
    if width * height != points or points > MAX_CLOUD_POINTS:
        raise WorkbookError(f"expected WIDTH x HEIGHT = POINTS <= {MAX_CLOUD_POINTS}, got {width} x {height} and "
                            f"{points}", file=path, field="POINTS")
    per_point = sum(n * c for n, c in zip(sizes, counts))
    room = size - offset
    need = {"binary": points * per_point, "ascii": points * len(fields),
            "binary_compressed": 8 + points * per_point // 1000}[data]   # LZF shrinks at most about 100-fold
    if need > room:
        raise WorkbookError(f"the header claims {points} points, more than the file's {size} bytes can hold",
                            file=path, field="POINTS")


def _check_ply_header(path: Path, head: bytes, size: int) -> None:
    """Refuse a PLY header whose element counts need more bytes than the file has."""
    end = head.find(b"end_header")
    if not head.startswith(b"ply") or end < 0:
        raise WorkbookError("not a PLY file: no 'ply' ... 'end_header' header", file=path)
    binary, need, element = False, 0, None
    for raw in head[:end].decode("ascii", "replace").splitlines():
        words = raw.split()
        if not words:
            continue
        if words[0] == "format" and len(words) >= 2:
            binary = words[1] != "ascii"
        elif words[0] == "element" and len(words) == 3:
            element = _header_int(path, "element", words[2])
            if element > MAX_CLOUD_POINTS * 10:
                raise WorkbookError(f"expected at most {MAX_CLOUD_POINTS * 10} entries, got {element}",
                                    file=path, field="element")
        elif words[0] == "property" and element is not None and len(words) >= 3:
            kind = words[2] if words[1] == "list" else words[1]   # a list takes at least its count
            need += element * (_PLY_SIZES.get(kind, 1) if binary else 2)   # ascii: a digit and a separator
    if need > size:
        raise WorkbookError(f"the header claims more entries than the file's {size} bytes can hold", file=path,
                            field="element")


def load_cloud(path) -> Cloud:
    """Read a PCD or PLY file into a Cloud (points and colours). The file is
    untrusted: its header may not ask for more points than its size can
    hold, and points that are NaN or infinite are refused."""
    path = _cloud_path(path)
    _, size = regular_file(path, "point cloud file", MAX_CLOUD_BYTES)
    head = read_bytes(path, "point cloud file", MAX_CLOUD_BYTES, count=65536)
    if path.suffix.lower() == ".pcd":
        _check_pcd_header(path, head, size)
    else:
        _check_ply_header(path, head, size)
    with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):   # no warnings on stdout
        pcd = o3d.io.read_point_cloud(str(path))
    if len(pcd.points) == 0:
        raise WorkbookError("no points could be read", file=path)
    cloud = Cloud.from_open3d(pcd)
    if not (all_finite(cloud.points) and all_finite(cloud.colors)):
        raise WorkbookError("holds points or colours that are NaN or infinite", file=path)
    return cloud
