"""How a perception result's clusters compare with the scene's ground truth, from the labels the pipeline ignores (grading only)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import BACKGROUND, Cloud


def merges_and_fragments(result, cloud: Cloud, *, share: float = 0.1, min_points: int = 200) -> tuple:
    """(merged, fragmented) for one perceived scene, from the labels the pipeline ignores.

    merged: clusters that hold two objects or more, each at least `share` of
    the cluster's points. fragmented: objects with at least `min_points`
    visible points in `cloud` that are the majority of two clusters or more.
    `result` is a PerceptionResult of `cloud`."""
    merged, owners = 0, {}
    for cluster in result.clusters:
        truth = cluster.labels[cluster.labels >= 0]
        if not len(truth):
            continue
        shares = np.bincount(truth, minlength=len(cloud.names)) / len(cluster)
        merged += int((shares >= share).sum() > 1)
        owners.setdefault(int(shares.argmax()), []).append(len(cluster))
    visible = np.bincount(cloud.labels[cloud.labels >= 0], minlength=len(cloud.names))
    fragmented = sum(1 for k, sizes in owners.items() if len(sizes) > 1 and visible[k] >= min_points)
    return merged, fragmented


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


def match_clusters(result, cloud: Cloud) -> list:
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
