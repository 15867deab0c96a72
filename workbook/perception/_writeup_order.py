"""The write-ups' way of perceiving, to be timed against: their order and methods.

    theirs = perceive_writeup(cloud)                   # bench/perception.py, notebook 02

The write-ups ran the k-d tree outlier filter on the whole cloud first, then
the voxel grid, the pass-through and RANSAC, and Euclidean clustering with a
k-d tree after them (PCL's), with no normals (they estimated them per
cluster, in the features). That is `perception.perceive`, the one stage
runner, given WRITEUP_ORDER for its stages and `writeup_params`.
"""
from __future__ import annotations

from ..geometry import Cloud
from ._pipeline import PerceptionParams, PerceptionResult, perceive

WRITEUP_ORDER = ("outlier", "voxel", "pass_through", "ransac")


def writeup_params(params: PerceptionParams | None = None) -> PerceptionParams:
    """`params` (default: the defaults) with the write-ups' methods: the k-d
    tree outlier filter and Euclidean clustering with a k-d tree."""
    return (params or PerceptionParams()).with_(outlier_method="kdtree", cluster_method="euclidean")


def perceive_writeup(cloud: Cloud, params: PerceptionParams | None = None) -> PerceptionResult:
    """`cloud` perceived the write-ups' way: their order and methods (see the module doc)."""
    return perceive(cloud, writeup_params(params), order=WRITEUP_ORDER)
