"""The same stages in another order: the write-ups' way, to be timed against.

    theirs = perceive_writeup(cloud)                   # bench/perception.py, notebook 02
    result = perceive_in_order(cloud, params, ("pass_through", "voxel", "outlier"))   # a floating capture

The write-ups ran the k-d tree outlier filter on the whole cloud first, then
the voxel grid, the pass-through and RANSAC, and Euclidean clustering with a
k-d tree after them (PCL's), with no normals (they estimated them per
cluster, in the features). `perceive_in_order` runs the stage functions
`perception.perceive` runs (stages.py), in any order of STAGES, and finishes
as it does: grid clustering begins just before the voxel grid if that is the
last stage (after the last stage if there is none; elsewhere it is
'euclidean'), and the features' normals, if given, run right after the voxel
grid (after the last stage if there is none).
"""
from __future__ import annotations

from ..geometry import Cloud
from ..base import WorkbookError
from ._neighbourhood import Neighbourhood, NormalsStage
from ._pipeline import PerceptionParams, PerceptionResult, StageLog, clusters_of
from ._stages import crop_box, downsample, drop_outliers, join_neighbours, remove_table, start

STAGES = ("pass_through", "ransac", "outlier", "voxel")   # perceive's order (clustering after them)
WRITEUP_ORDER = ("outlier", "voxel", "pass_through", "ransac")


def writeup_params(params: PerceptionParams | None = None) -> PerceptionParams:
    """`params` (default: the defaults) with the write-ups' methods: the k-d
    tree outlier filter and Euclidean clustering with a k-d tree."""
    return (params or PerceptionParams()).with_(outlier_method="kdtree", cluster_method="euclidean")


def perceive_writeup(cloud: Cloud, params: PerceptionParams | None = None) -> PerceptionResult:
    """`cloud` perceived the write-ups' way: their order and methods (see the module doc)."""
    return perceive_in_order(cloud, writeup_params(params), WRITEUP_ORDER)


def check_order(order) -> tuple:
    """`order` as a tuple, if it names distinct stages of STAGES; else WorkbookError."""
    order = tuple(order)
    if not order or len(set(order)) != len(order) or not set(order) <= set(STAGES):
        raise WorkbookError(f"expected distinct stages among {', '.join(STAGES)}, got {order}", field="order")
    return order


def perceive_in_order(cloud: Cloud, params: PerceptionParams | None = None, order=WRITEUP_ORDER,
                      normals: NormalsStage | None = None) -> PerceptionResult:
    """`perception.perceive` with its stages in `order` (a tuple of STAGES;
    leaving out "ransac" suits a cloud with no table, like a floating
    capture). `normals`: the features' normals stage, as for perceive."""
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
