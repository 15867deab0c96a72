"""Fragments are not objects: small clusters beside a larger one, joined to it or dropped.

Segmentation sometimes cuts one object into a large cluster and a few small
pieces (a book's spine, a box's far edge seen through a gap). Labelled on
its own, a piece can score higher than the object it came from, or take
another object's name. `find_fragments` decides, cluster by cluster, from
the clusters' sizes, where they lie and what they were labelled:

* a cluster is a *fragment* of an object's cluster when its nearest point
  lies within `FragmentRule.gap` metres of that cluster's, or of one of
  that cluster's fragments', and it has fewer than `FragmentRule.share`
  times that object cluster's points (of several, the nearest);
* a fragment of fewer than `FragmentRule.min_points` points (too few to
  be an object of its own) *joins* the parent when it has the parent's
  label or is labelled unknown (their points together are one object,
  labelled again), and is *dropped* when it has another object's label;
* any other is kept, whatever its label: a small object half hidden behind
  a larger one is still itself, a second instance of the same object (two
  soaps side by side, one partly hidden) stays a second object, and an
  object the model does not know, standing beside one it knows, stays
  unknown.

Every count is of the clusters' (down-sampled) points; distances in metres,
world frame. The decision is the library's k-d tree (SciPy's cKDTree) over
each pair's points, a loop over pairs of clusters only.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..geometry import Cloud
from ..base import WorkbookError

JOINED, DROPPED = "joined", "dropped"


@dataclass(frozen=True)
class FragmentRule:
    """`share`: a fragment has fewer points than this share of its parent's;
    `gap` (m): its nearest point is at most this far from the parent's;
    `min_points`: a fragment with fewer points than this is joined (its
    parent's label, or unknown) or dropped (another object's); with more
    it is kept, as an object of its own.
    Measured on seeded close clutter (0.6 cm apart, 25 scenes, Euclidean
    clustering on the image grid): the pieces had 16 to 35 points, 5 to 17%
    of their object's, 0.9 to 2.9 cm from it (one piece from another piece);
    the smallest cluster of a whole object at least a quarter visible, 67.
    In the challenge's fused map, a 128-point distractor (unknown) stands
    within 3 cm of the book: it must stay an object of its own."""

    share: float = 0.25
    gap: float = 0.03
    min_points: int = 50

    def validate(self) -> "FragmentRule":
        if not 0.0 < self.share < 1.0:
            raise WorkbookError(f"expected a share in (0, 1), got {self.share}", field="share")
        if not 0.0 < self.gap <= 0.2:
            raise WorkbookError(f"expected a gap in (0, 0.2] m, got {self.gap}", field="gap")
        if not (isinstance(self.min_points, int) and self.min_points >= 0):
            raise WorkbookError(f"expected a whole number of points >= 0, got {self.min_points}", field="min_points")
        return self


def find_fragments(clusters, labels, unknown: str, rule: FragmentRule | None = None) -> tuple:
    """(root (K,), fate (K,)) for K labelled clusters: `root[i]` the cluster
    that i is a fragment of (i itself if it is none), `fate[i]` None (an
    object), JOINED (its points join root[i]'s) or DROPPED (not an object).
    Clusters are judged from the largest down, so a cluster's parent is
    already known to be an object or a fragment of one, joined or dropped
    (whose object is then the parent: a piece beside a piece belongs to the
    same object)."""
    rule = (rule or FragmentRule()).validate()
    sizes = np.array([len(c) for c in clusters])
    lo = np.array([c.points.min(axis=0) for c in clusters]).reshape(-1, 3)
    hi = np.array([c.points.max(axis=0) for c in clusters]).reshape(-1, 3)
    # (K, K) the gap between the clusters' bounding boxes (m): no two points are nearer than it
    box_gap = np.linalg.norm(np.maximum(0.0, np.maximum(lo[:, None] - hi[None], lo[None] - hi[:, None])), axis=2)
    root, fate, trees = np.arange(len(clusters)), [None] * len(clusters), {}
    near = (box_gap <= rule.gap) & (sizes[:, None] < sizes[None, :])   # (K, K) i may be a piece of j's object
    if not near.any():
        return root, fate                    # the common case, a tidy table: no cluster is near a larger one
    order = np.argsort(-sizes, kind="stable")
    for n, i in enumerate(order):
        best, best_gap = i, np.inf
        for j in order[:n]:                  # every larger cluster (or as large and earlier)
            r = root[j]
            if sizes[i] >= rule.share * sizes[r] or not near[i, j]:
                continue
            tree = trees.setdefault(j, cKDTree(clusters[j].points))
            gap = tree.query(clusters[i].points, k=1, distance_upper_bound=rule.gap)[0].min()
            if gap <= rule.gap and gap < best_gap:
                best, best_gap = r, gap
        if best == i:
            continue
        if sizes[i] >= rule.min_points:
            continue     # enough points to be an object of its own: a small one half hidden, a second soap
        root[i], fate[i] = best, JOINED if labels[i] in (labels[best], unknown) else DROPPED
    return root, fate


def join_clouds(clouds) -> Cloud:
    """One Cloud of several clusters' points (every per-point field
    concatenated; the first one's names, image shape and viewpoint)."""
    first = clouds[0]
    normals = None if any(c.normals is None for c in clouds) else np.concatenate([c.normals for c in clouds])
    return Cloud(np.concatenate([c.points for c in clouds]), np.concatenate([c.colors for c in clouds]),
                 np.concatenate([c.labels for c in clouds]), np.concatenate([c.pixels for c in clouds]),
                 list(first.names), first.image_shape, np.concatenate([c.weights for c in clouds]),
                 first.viewpoint, normals)
