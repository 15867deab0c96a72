"""The perception pipeline: a raw cloud in, one cluster per object out.

    result = perceive(cloud)                        # default PerceptionParams()
    result = perceive(cloud, params, GridNormals(features))   # with the features' normals
    result.clusters, result.centroids, result.stages

`perceive` runs the stages as notebooks 02-04 teach them, one line each
(stages.py): the pass-through, RANSAC's table taken away, then, on the
objects' points only, the statistical outlier filter, clustering and the
voxel grid, which keeps the clusters apart. The outlier filter and the
clustering take each point's neighbours from the image grid
(`outlier_method="pixels"`, see organised.py), which a cloud straight from
the camera gives for free; the clustering (`cluster_method="segment"`) is
the edge-aware comparator of comparator.py, which joins two neighbours
only if distance, surface and colour agree, so that objects 5 mm apart
stay apart ('grid' is plain Euclidean clustering on the grid). What they
find is passed from stage to stage in one `Neighbourhood`
(neighbourhood.py). A cloud that is not organised (a file, a voxel grid's)
gets the k-d tree versions (Open3D's outlier filter; the comparator with
each point's nearest points, or Euclidean clustering, after the voxel grid,
as PCL does it); a fused map of several views, with no viewpoint, gets
Euclidean clustering.
The features' normals are the features' own stage (features.GridNormals),
run after the voxel grid when one is given. The write-ups' order, kept to be
timed against, is the same runner given another order (writeup_order.py).
Each stage's output size and milliseconds are recorded in `result.stages`.
"""
from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field, fields, replace

import numpy as np

from ..geometry import Cloud
from ._clustering import centroids, dbscan_clusters, euclidean_clusters, filter_sizes
from ._comparator import Comparator, kdtree_segments
from ..base import WorkbookError, WorkbookWarning
from ._neighbourhood import Neighbourhood, NormalsStage
from ._plane import PlaneResult
from ._stages import OUTLIER_METHODS, outlier_method_name, crop_box, downsample, drop_outliers, join_neighbours, remove_table, start

CLUSTER_METHODS = ("segment", "grid", "euclidean", "dbscan")
SEGMENT_FIELDS = tuple(f.name for f in fields(Comparator) if f.name != "tolerance")   # PerceptionParams.segment's
STAGES = ("pass_through", "ransac", "outlier", "voxel")   # perceive's order (clustering after them)


@dataclass(frozen=True)
class PerceptionParams:
    """Every parameter of the pipeline, with its unit.

    pass_x, pass_y, pass_z: (low, high) metres, world frame: the box kept by
        the pass-through (the table top and what stands on it; y cuts the
        drop boxes away, z the table's legs and the floor).
    leaf: voxel grid cube side, metres.
    outlier_method: where the statistical filter finds a point's neighbours:
        'pixels', the 4 pixels beside it, or 'kdtree', its `outlier_k` nearest
        points (Open3D). 'pixels' needs an organised cloud (a camera's,
        before the voxel grid); on any other (a fused map, a file) it uses
        the k-d tree.
    outlier_k: neighbours the k-d tree filter looks at (count).
    outlier_std: how many standard deviations above the mean neighbour
        distance a point may be before it is dropped (unitless).
    ransac_distance: metres a point may be from the table plane and still be
        table. ransac_iterations: RANSAC samples (count).
    cluster_method: 'segment' (the default: the edge-aware comparator of
        comparator.py, two neighbours joined only if distance, surface and
        colour agree; on the image grid before the voxel grid, on any other
        cloud with a k-d tree after it), 'grid' (Euclidean clustering with neighbours from the
        image grid, on the raw points just before the voxel grid, which then
        keeps the clusters apart; on a cloud that is not organised there, it
        is 'euclidean'), 'euclidean' (neighbours from a k-d tree, after the
        voxel grid, as PCL does it) or 'dbscan'. What ran is what a
        result's `params` names (see method_that_ran); where it is not
        what was asked, the result's `asked_method` says so.
    cluster_tolerance: metres between neighbours in one cluster (grid and
        Euclidean).
    cluster_min_size, cluster_max_size: points a cluster may hold after the
        voxel grid (count; they depend on `leaf`).
    dbscan_eps: metres; dbscan_min_points: count.
    segment: the edge-aware comparator's thresholds (comparator.Comparator:
        gap, step, colour, min_points, seam_pairs, defined there once), its
        tolerance always `cluster_tolerance`. `with_` also takes them as
        segment_gap, segment_step, segment_colour, segment_min_points and
        segment_seam_pairs (0: no seam test; organised clouds only).
    seed: RANSAC's random seed.
    """

    pass_x: tuple = (0.3, 1.0)
    pass_y: tuple = (-0.5, 0.5)
    pass_z: tuple = (0.6, 1.1)
    leaf: float = 0.0075
    outlier_method: str = "pixels"
    outlier_k: int = 8
    outlier_std: float = 1.0
    ransac_distance: float = 0.01
    ransac_iterations: int = 50
    cluster_method: str = "segment"
    cluster_tolerance: float = 0.0125
    cluster_min_size: int = 15
    cluster_max_size: int = 5000
    dbscan_eps: float = 0.0125
    dbscan_min_points: int = 5
    segment: Comparator = Comparator()
    seed: int = 0

    def __post_init__(self):
        object.__setattr__(self, "outlier_method", outlier_method_name(self.outlier_method))
        if isinstance(self.segment, Comparator) and self.segment.tolerance != self.cluster_tolerance:
            object.__setattr__(self, "segment", replace(self.segment, tolerance=self.cluster_tolerance))

    def validate(self) -> "PerceptionParams":
        """These parameters, if every one is in range; else WorkbookError naming the field."""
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
        if not isinstance(self.segment, Comparator):
            raise WorkbookError(f"expected a Comparator, got {type(self.segment).__name__}", field="segment")
        self.segment.validate()
        if self.cluster_min_size > self.cluster_max_size:
            raise WorkbookError(f"the minimum cluster size ({self.cluster_min_size}) is above the maximum "
                                f"({self.cluster_max_size})", field="cluster_min_size")
        if self.outlier_method not in OUTLIER_METHODS:
            raise WorkbookError(f"expected pixels or kdtree, got {self.outlier_method!r}", field="outlier_method")
        if self.cluster_method not in CLUSTER_METHODS:
            raise WorkbookError(f"expected one of {', '.join(CLUSTER_METHODS)}, got {self.cluster_method!r}",
                                field="cluster_method")
        return self

    def with_(self, **changes) -> "PerceptionParams":
        """A validated copy with `changes` (field name -> value; segment_NAME
        sets the comparator's NAME, e.g. segment_seam_pairs=0)."""
        segment = {name[len("segment_"):]: changes.pop(name) for name in list(changes)
                   if name.startswith("segment_") and name[len("segment_"):] in SEGMENT_FIELDS}
        if segment:
            changes["segment"] = replace(changes.get("segment", self.segment), **segment)
        return replace(self, **changes).validate()

    @property
    def comparator(self) -> Comparator:
        """The segmentation's comparator.Comparator (`segment`, with the pipeline's tolerance)."""
        return self.segment

    @property
    def box(self) -> tuple:
        """((x0, x1), (y0, y1), (z0, z1)) metres, world frame: the pass-through's box."""
        return (self.pass_x, self.pass_y, self.pass_z)


@dataclass(frozen=True)
class Stage:
    """One stage's record: its `name`, the `points` it left (count) and its
    milliseconds (logged only; nothing depends on them)."""

    name: str
    points: int
    ms: float


@dataclass(frozen=True, eq=False)
class PerceptionResult:
    """What recognition works on, from `perceive` (one table) or
    `survey.perceive_tables` (a fused map, table by table). Metres, world frame.

    clusters: K Clouds, one per object found (perceive: largest first;
        perceive_tables: table by table).
    centroids: (K, 3) each cluster's weighted mean point.
    tables: K names of the table each cluster stands on (perceive_tables),
        or K times None (perceive).
    found_plane: segmentation.PlaneResult, RANSAC's table (None without
        RANSAC, and for perceive_tables: see per_table).
    objects: the cloud after every stage but clustering (N points; None for
        perceive_tables), and labels (N,) its cluster of each point (-1: none).
    stages: each stage's Stage record, in the order they ran.
    params: the PerceptionParams used (perceive_tables: as given, before
        each table's pass-through box).
    per_table: table name -> that table's PerceptionResult (perceive_tables; else empty).
    asked_method: the cluster_method asked for, when the cloud could not
        take it and `params.cluster_method` (the one that ran) is another
        (see method_that_ran); else None.
    """

    clusters: list
    centroids: np.ndarray
    tables: list
    found_plane: PlaneResult | None = None
    objects: Cloud | None = None
    labels: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    stages: list = field(default_factory=list)
    params: PerceptionParams | None = None
    per_table: dict = field(default_factory=dict)
    asked_method: str | None = None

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
        """Milliseconds of every stage (and of every table's, for perceive_tables)."""
        return float(sum(s.ms for s in self.stages) + sum(r.total_ms for r in self.per_table.values()))

    def stage_table(self) -> list:
        """The stages as rows {'stage', 'points', 'ms'} (for a report)."""
        return [{"stage": s.name, "points": s.points, "ms": round(s.ms, 2)} for s in self.stages]


class StageLog:
    """The stages' records as they run: `log(name, work)` records the stage
    that just returned `work` (its `count()` of points, and the time since
    the last record); `log.hold(name, work)` keeps the time of a stage that
    is recorded later (grid clustering, begun before the voxel grid). Every
    moment between two records goes to one stage."""

    def __init__(self):
        self.stages = []
        self._held = {}
        self._last = time.perf_counter()

    def _lap(self) -> float:
        now = time.perf_counter()
        ms, self._last = 1000 * (now - self._last), now
        return ms

    def __call__(self, name: str, work: Neighbourhood) -> Neighbourhood:
        self.stages.append(Stage(name, work.count(), self._held.pop(name, 0.0) + self._lap()))
        return work

    def hold(self, name: str, work: Neighbourhood) -> Neighbourhood:
        self._held[name] = self._held.get(name, 0.0) + self._lap()
        return work


def cluster_labels(points: np.ndarray, p: PerceptionParams) -> np.ndarray:
    """(N,) cluster of each of (N, 3) points with the k-d tree method and
    sizes of `p` ('grid', which needs the image, is 'euclidean' here;
    'segment' is the comparator's k-d tree version, which needs the Cloud:
    see cloud_labels)."""
    if p.cluster_method in ("grid", "euclidean", "segment"):
        return euclidean_clusters(points, p.cluster_tolerance, p.cluster_min_size, p.cluster_max_size)
    return dbscan_clusters(points, p.dbscan_eps, p.dbscan_min_points, p.cluster_min_size, p.cluster_max_size)


def cloud_labels(cloud: Cloud, p: PerceptionParams) -> np.ndarray:
    """(N,) cluster of each point of a `cloud` off the image grid with the
    k-d tree method and sizes of `p`: 'segment' is the comparator with
    each point's nearest points as its neighbours
    (comparator.kdtree_segments), the others as cluster_labels. A cloud
    with no viewpoint (survey's fused map of several views) gets
    'euclidean': on the challenge world's map the comparator cut the duck
    (a distractor) at its beak, where colour and a concave crease meet, and
    survey's tables keep their objects well apart."""
    if p.cluster_method != "segment" or cloud.viewpoint is None:
        return cluster_labels(cloud.points, p)
    return filter_sizes(kdtree_segments(cloud, p.comparator), p.cluster_min_size, p.cluster_max_size)


def split_clusters(cloud: Cloud, labels: np.ndarray, k: int) -> list:
    """The K sub-clouds of `cloud` with labels 0..k-1 (in each, the points in
    their order): one sort and one copy for all of them."""
    if k == 0:
        return []
    clustered = np.flatnonzero(labels >= 0)
    order = clustered[np.argsort(labels[clustered], kind="stable")]
    together = cloud.select(order)
    bounds = np.cumsum(np.bincount(labels[clustered], minlength=k))[:-1]
    starts, ends = np.concatenate([[0], bounds]), np.concatenate([bounds, [len(order)]])
    return [together.select(slice(a, b)) for a, b in zip(starts, ends)]


def method_that_ran(asked: str, on_grid: bool, viewpoint: bool) -> str:
    """The cluster method that runs when `asked` is asked for, on a cloud
    whose components were found on the image grid (`on_grid`, stages.
    join_neighbours) and that has a `viewpoint` or not: 'grid' off the grid
    is 'euclidean'; 'segment' needs the viewpoint (its normals face the
    camera), without it 'grid' on the grid and 'euclidean' off it."""
    if asked == "segment" and not viewpoint:
        return "grid" if on_grid else "euclidean"
    if asked == "grid" and not on_grid:
        return "euclidean"
    return asked


def clusters_of(work: Neighbourhood, p: PerceptionParams, log: StageLog) -> PerceptionResult:
    """The last stage, clustering finished after the voxel grid, where the
    sizes are counted: grid clustering's components (join_neighbours) kept
    if `p` allows their size, else the k-d tree methods on the points in
    play; each cluster's cloud and centroid. Recorded as stage 'cluster'
    (with the time grid clustering took before the voxel grid). The
    result's params name the method that ran (method_that_ran): when it is
    not the one asked for, `asked_method` keeps that and, for an explicit
    'grid', a WorkbookWarning says so (the default 'segment' on a fused map
    with no viewpoint, survey's usual case, is Euclidean by design and is
    only reported). Warns when nothing is found."""
    objects = work.cloud
    if work.components is not None:
        labels = filter_sizes(work.components, p.cluster_min_size, p.cluster_max_size)
    else:
        labels = cloud_labels(objects, p)
    ran = method_that_ran(p.cluster_method, work.components is not None, objects.viewpoint is not None)
    asked = None
    if ran != p.cluster_method:
        asked, p = p.cluster_method, replace(p, cluster_method=ran)
        if asked == "grid":
            warnings.warn(WorkbookWarning("cluster_method 'grid' needs an organised cloud (a camera's, before the "
                                          "voxel grid) and this one is not: Euclidean clustering ran instead"),
                          stacklevel=3)
    k = int(labels.max()) + 1 if len(labels) and labels.max() >= 0 else 0
    clusters = split_clusters(objects, labels, k)
    cents = centroids(objects.points, labels, objects.weights)
    log("cluster", work.but(labels=labels))
    if k == 0:
        warnings.warn(WorkbookWarning("nothing found on the table: no clusters"), stacklevel=3)
    return PerceptionResult(clusters, cents, [None] * k, work.table, objects, labels, log.stages, p,
                            asked_method=asked)


def check_order(order) -> tuple:
    """`order` as a tuple, if it names distinct stages of STAGES; else WorkbookError."""
    order = tuple(order)
    if not order or len(set(order)) != len(order) or not set(order) <= set(STAGES):
        raise WorkbookError(f"expected distinct stages among {', '.join(STAGES)}, got {order}", field="order")
    return order


def perceive(cloud: Cloud, params: PerceptionParams | None = None,
             normals: NormalsStage | None = None, order=STAGES) -> PerceptionResult:
    """Run the pipeline on a world-frame `cloud`, stage by stage as notebooks
    02-04 teach it (stages.py; what the stages pass on: neighbourhood.py).

    `normals`: the features' normals stage (features.GridNormals(config)),
    run after the voxel grid if it applies (an organised cloud there, with
    a viewpoint); None: the clusters carry no normals (the features then
    estimate Open3D's).

    `order`: the stages, distinct names of STAGES, in the order they run
    (default STAGES, the notebooks' order; leaving out "ransac" suits a
    cloud with no table, like a floating capture; the write-ups' order:
    writeup_order.WRITEUP_ORDER). Grid clustering begins just before the
    voxel grid if that is the last stage (after the last stage if there is
    none; elsewhere it is 'euclidean'), and the normals run right after the
    voxel grid (after the last stage if there is none).

    Raises WorkbookError for an empty or all-NaN cloud, bad parameters or
    order, or a cloud with no plane; warns and returns no clusters when
    nothing stands on the table.
    """
    p = (params or PerceptionParams()).validate()
    order = check_order(order)
    run = {"pass_through": lambda w: crop_box(w, p.box),
           "ransac": lambda w: remove_table(w, p.ransac_distance, p.ransac_iterations, p.seed),
           "outlier": lambda w: drop_outliers(w, p.outlier_method, p.outlier_k, p.outlier_std),
           "voxel": lambda w: downsample(w, p.leaf)}
    log = StageLog()
    work = log("input", start(cloud, p.box if order[0] == "pass_through" else None))
    for name in order:
        if name == "voxel" == order[-1]:
            work = log.hold("cluster", join_neighbours(work, p.cluster_method, p.cluster_tolerance, p.comparator))
        work = log(name, run[name](work))
        if name == "voxel":
            work = _with_normals(work, normals, log)
    if "voxel" not in order:
        work = log.hold("cluster", join_neighbours(work, p.cluster_method, p.cluster_tolerance, p.comparator))
        work = _with_normals(work, normals, log)
    return clusters_of(work, p, log)


def _with_normals(work: Neighbourhood, normals: NormalsStage | None, log: StageLog) -> Neighbourhood:
    """`work` after the normals stage, recorded as 'normals', if it is given and applies."""
    if normals is None or not normals.applies(work):
        return work
    return log("normals", normals(work))
