"""How a perception result's clusters compare with the scene's ground truth: merged objects and fragmented ones (grading only)."""
from __future__ import annotations

import numpy as np

from ..geometry import Cloud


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
