"""The perception pipeline: a raw cloud in, one cluster per object out.

    result = perceive(cloud)                  # default PerceptionParams()
    result.clusters, result.centroids, result.stages

Stages, in the default (cheap) order: pass-through, RANSAC table removal,
then on the objects only the statistical outlier filter, Euclidean
clustering, the voxel grid, which keeps the clusters apart, and the
features' normals. The outlier filter and the clustering take each point's
neighbours from the image grid (`outlier_method="grid"`,
`cluster_method="grid"`, see organised.py), which a cloud straight from the
camera gives for free; a cloud that is not organised (a fused map, a file)
gets the k-d tree versions (Open3D's outlier filter; Euclidean clustering
after the voxel grid, as PCL does it).
`PerceptionParams.order` reorders the first four, so the write-ups' way
(`writeup_params()`: the k-d tree outlier filter on the full cloud first)
can be timed against it. Each stage's output size and milliseconds are
recorded in `result.stages` (grid clustering's among them, listed last).
"""
from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field, replace

import numpy as np

from .cloud import BACKGROUND, Cloud
from .clustering import centroids, dbscan_clusters, euclidean_clusters, filter_sizes, grid_clusters
from .errors import WorkbookError
from .features import FeatureConfig
from .filters import Subset, check_cloud, crop, crop_index, statistical_outlier, voxel_grid
from .organised import ImageNeighbours, grid_normals, is_organised, outlier_mask
from .segmentation import ransac_plane

STAGES = ("pass_through", "ransac", "outlier", "voxel")
WRITEUP_ORDER = ("outlier", "voxel", "pass_through", "ransac")
OUTLIER_METHODS = ("grid", "kdtree")
CLUSTER_METHODS = ("grid", "euclidean", "dbscan")


@dataclass(frozen=True)
class PerceptionParams:
    """Every parameter of the pipeline, with its unit.

    pass_x, pass_y, pass_z: (low, high) metres, world frame: the box kept by
        the pass-through (the table top and what stands on it; y cuts the
        drop boxes away, z the table's legs and the floor).
    leaf: voxel grid cube side, metres.
    outlier_method: where the statistical filter finds a point's neighbours:
        'grid', the 4 pixels beside it, or 'kdtree', its `outlier_k` nearest
        points (Open3D). The grid needs an organised cloud (a camera's,
        before the voxel grid); on any other (a fused map, a file) 'grid'
        uses the k-d tree.
    outlier_k: neighbours the k-d tree filter looks at (count).
    outlier_std: how many standard deviations above the mean neighbour
        distance a point may be before it is dropped (unitless).
    ransac_distance: metres a point may be from the table plane and still be
        table. ransac_iterations: RANSAC samples (count).
    cluster_method: 'grid' (Euclidean clustering with neighbours from the
        image grid, on the raw points just before the voxel grid, which then
        keeps the clusters apart, or after the last stage if the order has
        no voxel grid; when the voxel grid is not the last stage, or the
        cloud there is not organised, it is 'euclidean'), 'euclidean'
        (neighbours from a k-d tree, after the voxel grid, as PCL does it)
        or 'dbscan'.
    cluster_tolerance: metres between neighbours in one cluster (grid and
        Euclidean).
    cluster_min_size, cluster_max_size: points a cluster may hold after the
        voxel grid (count; they depend on `leaf`).
    dbscan_eps: metres; dbscan_min_points: count.
    normals: estimate the features' surface normals from the image grid,
        at the voxel grid (after the last stage if the order has none), on
        an organised cloud with a viewpoint (see `perceive`).
    order: the stages before clustering, in order (see STAGES; leaving out
        "ransac" suits a cloud with no table, like a floating capture).
    seed: RANSAC's random seed.
    """

    pass_x: tuple = (0.3, 1.0)
    pass_y: tuple = (-0.5, 0.5)
    pass_z: tuple = (0.6, 1.1)
    leaf: float = 0.0075
    outlier_method: str = "grid"
    outlier_k: int = 8
    outlier_std: float = 1.0
    ransac_distance: float = 0.01
    ransac_iterations: int = 50
    cluster_method: str = "grid"
    cluster_tolerance: float = 0.0125
    cluster_min_size: int = 15
    cluster_max_size: int = 5000
    dbscan_eps: float = 0.0125
    dbscan_min_points: int = 5
    normals: bool = True
    order: tuple = STAGES
    seed: int = 0

    def validate(self) -> "PerceptionParams":
        for name in ("pass_x", "pass_y", "pass_z"):
            low, high = getattr(self, name)
            if not low <= high:
                raise WorkbookError(f"expected (low, high) with low <= high, got {getattr(self, name)}", field=name)
        for name in ("leaf", "outlier_std", "ransac_distance", "cluster_tolerance", "dbscan_eps"):
            if not getattr(self, name) > 0:
                raise WorkbookError(f"expected a positive number, got {getattr(self, name)}", field=name)
        for name in ("outlier_k", "ransac_iterations", "cluster_min_size", "cluster_max_size", "dbscan_min_points"):
            value = getattr(self, name)
            if not (isinstance(value, (int, np.integer)) and value >= 1):
                raise WorkbookError(f"expected a whole number >= 1, got {value}", field=name)
        if self.cluster_min_size > self.cluster_max_size:
            raise WorkbookError(f"the minimum cluster size ({self.cluster_min_size}) is above the maximum "
                                f"({self.cluster_max_size})", field="cluster_min_size")
        if self.outlier_method not in OUTLIER_METHODS:
            raise WorkbookError(f"expected grid or kdtree, got {self.outlier_method!r}", field="outlier_method")
        if self.cluster_method not in CLUSTER_METHODS:
            raise WorkbookError(f"expected one of {', '.join(CLUSTER_METHODS)}, got {self.cluster_method!r}",
                                field="cluster_method")
        if len(set(self.order)) != len(self.order) or not set(self.order) <= set(STAGES):
            raise WorkbookError(f"expected distinct stages among {', '.join(STAGES)}, got {self.order}",
                                field="order")
        return self

    def with_(self, **changes) -> "PerceptionParams":
        return replace(self, **changes).validate()


@dataclass
class Stage:
    name: str
    points: int
    ms: float


@dataclass
class PerceptionResult:
    """`clusters`: one Cloud per object found, largest first; `centroids`
    (K, 3) metres, world frame; `objects`: the cloud after every stage but
    clustering, and `labels` its cluster of each point (-1: none); `table`
    and `plane` (4,): RANSAC's plane and its points, when the order holds
    "ransac"; `stages`: size and time after each stage."""

    clusters: list
    centroids: np.ndarray
    found_plane: object
    objects: Cloud | None
    labels: np.ndarray
    stages: list = field(default_factory=list)
    params: PerceptionParams | None = None

    @property
    def table(self) -> Cloud | None:
        """RANSAC's inliers: the table's points (None without RANSAC)."""
        return self.found_plane.inliers if self.found_plane is not None else None

    @property
    def plane(self) -> np.ndarray | None:
        """(4,) the table plane (a, b, c, d), unit normal up (None without RANSAC)."""
        return self.found_plane.model if self.found_plane is not None else None

    @property
    def total_ms(self) -> float:
        return float(sum(s.ms for s in self.stages))

    def stage_table(self) -> list:
        return [{"stage": s.name, "points": s.points, "ms": round(s.ms, 2)} for s in self.stages]


def writeup_params(params: "PerceptionParams | None" = None) -> PerceptionParams:
    """`params` (default: the defaults) the write-ups' way: their order, with
    the k-d tree outlier filter on the full cloud first, Euclidean
    clustering with a k-d tree after the voxel grid (PCL's), and no normals
    (they estimated them per cluster, in the features)."""
    return (params or PerceptionParams()).with_(order=WRITEUP_ORDER, outlier_method="kdtree",
                                                cluster_method="euclidean", normals=False)


def _run_filter(name, cloud, p):
    if name == "pass_through":
        return crop(cloud, (p.pass_x, p.pass_y, p.pass_z))
    return statistical_outlier(cloud, p.outlier_k, p.outlier_std)


def split_clusters(cloud: Cloud, labels: np.ndarray, k: int) -> list:
    """The K sub-clouds of `cloud` with labels 0..k-1 (in each, the points in
    their order): one sort and one copy for all of them."""
    if k == 0:
        return []
    clustered = np.flatnonzero(labels >= 0)
    order = clustered[np.argsort(labels[clustered], kind="stable")]
    together = cloud.select(order)
    bounds = np.cumsum(np.bincount(labels[clustered], minlength=k))[:-1]
    return [together.select(slice(a, b)) for a, b in zip(np.r_[0, bounds], np.r_[bounds, len(order)])]


def _wants_normals(cloud, p, features) -> bool:
    return (p.normals and features.normal_method == "grid" and cloud.normals is None and cloud.viewpoint is not None
            and is_organised(cloud))


@dataclass
class _Filtered:
    """What the grid outlier filter leaves for the stage right after it (or
    the clustering, if it is the last stage): its result is
    `parent.select(keep)`, and `neighbours` are the parent's image
    neighbours with the rejects dropped."""
    parent: Cloud
    keep: np.ndarray
    neighbours: ImageNeighbours

    def clusters(self, tolerance: float) -> np.ndarray:
        """Grid clustering's components of the filtered cloud, from these neighbours."""
        return grid_clusters(self.parent, tolerance, self.neighbours)[self.keep]


def cluster_labels(points: np.ndarray, p: PerceptionParams) -> np.ndarray:
    """Cluster (N, 3) points with the method and sizes of `p` ('grid', which
    needs the image, falls back to 'euclidean' here)."""
    if p.cluster_method in ("grid", "euclidean"):
        return euclidean_clusters(points, p.cluster_tolerance, p.cluster_min_size, p.cluster_max_size)
    return dbscan_clusters(points, p.dbscan_eps, p.dbscan_min_points, p.cluster_min_size, p.cluster_max_size)


def perceive(cloud: Cloud, params: PerceptionParams | None = None,
             features: FeatureConfig | None = None) -> PerceptionResult:
    """Run the pipeline on a world-frame cloud.

    With `params.normals` (the default) and `features.normal_method` 'grid'
    (the default FeatureConfig's), the surface normals the features use are
    estimated from the image grid after the voxel grid: each new point gets
    the normal at its cube's first raw point, the point whose label and pixel
    it keeps (organised.grid_normals with the raw points as neighbours; the
    same as estimating every raw point's normal before the voxel grid and
    keeping the first, for a quarter of the work). A cloud that is not
    organised there gets none, and its clusters Open3D's later.

    Raises WorkbookError for an empty or all-NaN cloud, bad parameters, or a
    cloud with no plane; warns and returns no clusters when nothing stands on
    the table.
    """
    p = (params or PerceptionParams()).validate()
    stages = []
    t = time.perf_counter()

    def lap() -> float:
        """Milliseconds since the last lap."""
        nonlocal t
        now = time.perf_counter()
        ms, t = 1000 * (now - t), now
        return ms

    def mark(name, n):
        stages.append(Stage(name, int(n), lap()))

    def add_normals(c, fine=None, filtered=None):
        """`c` with the features' grid normals, if wanted: at each of its points or, for `c` a
        voxel grid of the organised `fine`, at each cube's first point of `fine` (the point whose
        label and pixel the cube keeps)."""
        source = c if fine is None else fine
        if not _wants_normals(source, p, features):
            return c
        if filtered is not None:   # the outlier filter's neighbours, its rejects dropped
            source, neighbours = filtered.parent, filtered.neighbours
        else:
            neighbours = ImageNeighbours(source, features.normal_step)
        which = None if fine is None else neighbours.grid.points_at(c.pixels)
        c = replace(c, normals=grid_normals(source, features.normal_step, features.normal_radius, neighbours, which))
        mark("normals", len(c))
        return c

    features = features or FeatureConfig()
    raw, box = cloud, (p.pass_x, p.pass_y, p.pass_z)
    # A finite pass-through box drops NaN and infinite points itself (a comparison with NaN is false),
    # so a cloud that meets one first is checked for them only if nothing is left after it.
    crop_first = p.order[:1] == ("pass_through",) and bool(np.isfinite(box).all())
    if len(cloud) == 0 or not crop_first:
        cloud = check_cloud(cloud, "perception")
    mark("input", len(cloud))
    found = None
    components = None  # grid clustering: each point's component, found on the raw points before the voxel grid
    cluster_ms = 0.0   # its time, added to the cluster stage at the end
    filtered = None    # the grid outlier filter's neighbours, for the stage right after it
    for position, name in enumerate(p.order):
        carried, filtered = filtered, None
        if name == "pass_through" and p.order[position + 1:position + 2] == ("ransac",):
            cloud = Subset(cloud, crop_index(cloud, box))   # RANSAC copies the rest
        elif name == "ransac":
            if len(cloud) < 3:
                raise WorkbookError(f"only {len(cloud)} points are left before RANSAC: no table to find "
                                    "(check pass_x, pass_y, pass_z)", field="pass_z")
            found = ransac_plane(cloud, p.ransac_distance, p.ransac_iterations, seed=p.seed)
            cloud = found.outliers
        elif name == "outlier" and p.outlier_method == "grid" and is_organised(cloud):
            neighbours = ImageNeighbours(cloud, features.normal_step)
            keep = outlier_mask(neighbours, p.outlier_std)
            filtered = _Filtered(cloud, keep, neighbours.drop(keep))
            cloud = cloud.select(keep)
        elif name == "voxel":
            if p.cluster_method == "grid" and name == p.order[-1] and is_organised(cloud):
                components = (carried.clusters(p.cluster_tolerance) if carried is not None
                              else grid_clusters(cloud, p.cluster_tolerance))
                cluster_ms = lap()
            fine = cloud
            if components is not None:
                cloud, components = voxel_grid(cloud, p.leaf, components)
            else:
                cloud = voxel_grid(cloud, p.leaf)
            mark("voxel", len(cloud))
            cloud = add_normals(cloud, fine, carried)
            continue
        else:
            cloud = _run_filter(name, cloud, p)
        if position == 0 and crop_first and len(cloud) < 3:
            check_cloud(raw, "perception")   # an all-NaN cloud says so (else the next stage says what is wrong)
        mark(name, len(cloud))
    if "voxel" not in p.order:   # the last stage's cloud, and the outlier filter's neighbours if it was last
        cloud = add_normals(cloud, None, filtered)
    objects = cloud
    if components is None and p.cluster_method == "grid" and is_organised(objects):   # an order without the voxel grid
        components = (filtered.clusters(p.cluster_tolerance) if filtered is not None
                      else grid_clusters(objects, p.cluster_tolerance))
    if components is not None:
        labels = filter_sizes(components, p.cluster_min_size, p.cluster_max_size)
    else:
        labels = cluster_labels(objects.points, p)
    k = int(labels.max()) + 1 if len(labels) and labels.max() >= 0 else 0
    clusters = split_clusters(objects, labels, k)
    cents = centroids(objects.points, labels, objects.weights)
    # Listed last, as the stage that gives the clusters, with the time of grid clustering before the voxel grid.
    stages.append(Stage("cluster", int((labels >= 0).sum()), cluster_ms + lap()))
    if k == 0:
        warnings.warn("nothing found on the table: no clusters", stacklevel=2)
    return PerceptionResult(clusters, cents, found, objects, labels, stages, p)


@dataclass
class ClusterMatch:
    """How a cluster compares with the ground truth."""

    index: int
    points: int
    centroid: np.ndarray
    object: str | None
    purity: float
    table_fraction: float
    centroid_error: float | None


def majority_label(cluster: Cloud) -> int | None:
    """The ground-truth label most of a cluster's points carry (None if all
    are furniture or noise). Grading only."""
    objects = cluster.labels[cluster.labels >= 0]
    return int(np.bincount(objects).argmax()) if len(objects) else None


def match_clusters(result: PerceptionResult, cloud: Cloud) -> list:
    """For each cluster: the ground-truth object most of its points belong
    to, that purity, its share of table (background) points, and the distance
    from its centroid to the centroid of that object's visible points in the
    raw `cloud` (metres). Grading only: uses the labels the pipeline ignores."""
    out = []
    for i, c in enumerate(result.clusters):
        best = majority_label(c)
        if best is not None:
            name = cloud.names[best]
            purity = float(np.mean(c.labels == best))
            error = float(np.linalg.norm(result.centroids[i] - cloud.centre_of(name)))
        else:
            name, purity, error = None, 0.0, None
        out.append(ClusterMatch(i, len(c), result.centroids[i], name, purity,
                                float(np.mean(c.labels == BACKGROUND)), error))
    return out
