"""Stage 7: recognise the objects and write pick-and-place requests.

    rec = recognize(cloud)                      # perceive, then classify each cluster
    requests = plan_requests(rec, pick_list, boxes, test_scene_num)
    write_requests(requests, "out/output_3.yaml")

Each cluster gets the model's label and a confidence: the softmax of the
SVC's per-class scores, which scikit-learn builds from its one-vs-one votes
(a score in [0, 1], not a calibrated probability). Fragments (small pieces
segmentation cut off an object) first join their object's cluster or are
dropped (`workbook.fragments`). The pick pose is the cluster's centroid
(the centre of its raw points, metres, world frame); the place pose is a
slot above the box of the item's group, so that successive objects do not
land on one another. Reading and grading a requests file:
`workbook.requests_file`.
"""
from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import yaml

from .card import card_path
from .classifier import DEFAULT_MODEL, UNKNOWN, Classifier, load_model
from .cloud import Cloud
from .errors import WorkbookError
from .features import FeatureConfig, GridNormals
from .fragments import JOINED, FragmentRule, find_fragments, join_clouds
from .perception import PerceptionParams, PerceptionResult, perceive
from .requests_file import (ORIGINAL_PASS, ORIGINAL_TOLERANCE, STRICT_TOLERANCE,  # noqa: F401 (re-exported)
                            grade, load_requests)
from .yamlio import atomic_write_text

IDENTITY = (0.0, 0.0, 0.0, 1.0)
SLOT_MARGIN = 0.08  # metres between the outer place slots and a box's walls


@dataclass
class Recognition:
    """`labels` (K,) object names (or UNKNOWN), `confidence` (K,),
    `centroids` (K, 3) metres, world frame, one per cluster of `perception`
    (what perception found: its `clusters` and `centroids`); `classes` the
    classifier's objects; `novelty` (K,) the unknown-object test's distance
    (NaN without the test; see Classifier.label_features). `fragments`:
    the clusters segmentation found that were no objects (see
    workbook.fragments), each {points, label, fate ("joined" or "dropped"),
    into (the index of the cluster it joined, or None), centroid (3,) m};
    `perception` holds the clusters after they were joined or dropped."""

    labels: list
    confidence: np.ndarray
    centroids: np.ndarray
    perception: PerceptionResult
    classes: list = field(default_factory=list)
    novelty: np.ndarray | None = None
    fragments: list = field(default_factory=list)


@functools.lru_cache(maxsize=4)
def _load_default(path: str, model_hash: str, card_hash: str, features: FeatureConfig) -> Classifier:
    """The model at `path` for `features`, loaded once per content of its
    files (their hashes are part of the cache's key: a retrained model is
    loaded afresh)."""
    return load_model(path, features)


def default_classifier(features: FeatureConfig | None = None) -> Classifier:
    """The Classifier in models/default.skops, for `features` (default
    FeatureConfig()): loaded once, and again whenever the model file or its
    card changes (the cache is keyed by the sha256 of both files' bytes)."""
    digests = [hashlib.sha256(p.read_bytes()).hexdigest() if p.exists() else ""
               for p in (DEFAULT_MODEL, card_path(DEFAULT_MODEL))]
    return _load_default(str(DEFAULT_MODEL), *digests, features or FeatureConfig())


def recognize(seen: Cloud | PerceptionResult, classifier: Classifier | None = None,
              params: PerceptionParams | None = None, fragments: FragmentRule | None = FragmentRule()) -> Recognition:
    """Label each object found in `seen` with `classifier` (default:
    `default_classifier()`). `seen` is a world-frame Cloud, perceived here
    with `params`, or what perception already found in one (a
    PerceptionResult, e.g. of several tables); see `Classifier.label`.
    Fragments (`fragments`, a FragmentRule; None: keep every cluster) join
    the cluster they border or are dropped, and the joined clusters are
    labelled again: a pick pose is never a fragment's."""
    classifier = classifier or default_classifier()
    if isinstance(seen, Cloud):
        seen = perceive(seen, params, GridNormals(classifier.features))
    elif params is not None:
        raise WorkbookError("perception parameters apply to a cloud, not to what was already perceived",
                            field="params")
    labels, confidence, novelty = classifier.label(seen.clusters)
    rec = Recognition(labels, confidence, seen.centroids if seen.clusters else np.zeros((0, 3)), seen,
                      list(classifier.classes), novelty)
    return rec if fragments is None or not seen.clusters else _without_fragments(rec, classifier, fragments)


def _without_fragments(rec: Recognition, classifier: Classifier, rule: FragmentRule) -> Recognition:
    """`rec` with its fragments joined to their clusters or dropped (see
    workbook.fragments); the joined clusters labelled again. `rec` itself
    when there are none."""
    seen = rec.perception
    root, fate = find_fragments(seen.clusters, rec.labels, UNKNOWN, rule)
    if not any(fate):
        return rec
    keep = [i for i in range(len(fate)) if fate[i] is None]
    new_index = np.full(len(fate) + 1, -1)          # old cluster -> new (the last entry: a point of no cluster)
    new_index[keep] = np.arange(len(keep))
    new_index[:-1] = np.where(np.array([f == JOINED for f in fate]), new_index[root], new_index[:-1])
    clusters = [join_clouds([c for c, r, f in zip(seen.clusters, root, fate) if r == i and f in (None, JOINED)])
                for i in keep]
    centroids = np.array([c.centroid() for c in clusters])
    labels, confidence, novelty = list(rec.labels), rec.confidence.copy(), rec.novelty.copy()
    grown = [k for k, i in enumerate(keep) if len(clusters[k]) > len(seen.clusters[i])]
    again = classifier.label([clusters[k] for k in grown])
    labels, confidence, novelty = [labels[i] for i in keep], confidence[keep], novelty[keep]
    for n, k in enumerate(grown):
        labels[k], confidence[k], novelty[k] = again[0][n], again[1][n], again[2][n]
    dropped = [{"points": len(seen.clusters[i]), "label": rec.labels[i], "fate": fate[i],
                "into": int(new_index[i]) if fate[i] == JOINED else None,
                "centroid": [round(float(v), 4) for v in seen.centroids[i]]} for i in range(len(fate)) if fate[i]]
    point_labels = seen.labels if not len(seen.labels) else new_index[np.where(seen.labels >= 0, seen.labels, -1)]
    perception = replace(seen, clusters=clusters, centroids=centroids, tables=[seen.tables[i] for i in keep],
                         labels=point_labels)
    return Recognition(labels, confidence, centroids, perception, rec.classes, novelty, dropped)


def _pose(position, orientation=IDENTITY) -> dict:
    x, y, z = (round(float(v), 6) for v in position)
    qx, qy, qz, qw = (round(float(v), 6) for v in orientation)
    return {"position": {"x": x, "y": y, "z": z}, "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}


# Place slots on a 3 x 3 grid over a box's floor, filled corners first, then
# the middle, then the edges, so that the first objects land far apart.
_SLOT_ORDER = ((-1, -1), (1, 1), (-1, 1), (1, -1), (0, 0), (0, -1), (0, 1), (-1, 0), (1, 0))


def place_slot(box, k: int) -> np.ndarray:
    """(3,) the k-th place position in a box, at the height of its opening:
    a 3 x 3 grid kept SLOT_MARGIN inside the walls, corners first (k wraps
    round after nine)."""
    sx, sy, _ = box.size
    hx = max(0.0, sx / 2 - box.wall - SLOT_MARGIN)
    hy = max(0.0, sy / 2 - box.wall - SLOT_MARGIN)
    i, j = _SLOT_ORDER[k % len(_SLOT_ORDER)]
    return np.array(box.position) + [i * hx, j * hy, 0.0]


def plan_requests(rec: Recognition, pick_list, boxes, test_scene_num: int) -> dict:
    """Match each pick-list item, in order, to a recognised cluster with its
    label, each cluster used once, so one object answers one request (of
    several with the label, the one of the most raw points: the most of an
    object in view; then the most confident). An item no cluster is left
    for is not found. Returns {"object_list": [...] in the original's
    layout, "not_found": [names, one per item not found]}."""
    by_group = {b.group: b for b in boxes}
    used, requests, missing = set(), [], []
    filled = {b.group: 0 for b in boxes}
    for item in pick_list.items:
        if item.group not in by_group:
            raise WorkbookError(f"no drop box for group {item.group!r}; the boxes are "
                                f"{', '.join(by_group)}", file=pick_list.path, line=item.line, field="group")
        candidates = [i for i, name in enumerate(rec.labels) if name == item.name and i not in used]
        if not candidates:
            missing.append(item.name)
            continue
        i = max(candidates, key=lambda c: (float(rec.perception.clusters[c].weights.sum()), rec.confidence[c]))
        used.add(i)
        box = by_group[item.group]
        requests.append({"test_scene_num": int(test_scene_num), "arm_name": box.arm, "object_name": item.name,
                         "pick_pose": _pose(rec.centroids[i]),
                         "place_pose": _pose(place_slot(box, filled[item.group]))})
        filled[item.group] += 1
    return {"object_list": requests, "not_found": missing}


def write_requests(requests: dict, path) -> Path:
    """Write `output_N.yaml` atomically: {object_list: [...]} only, in a fixed
    key order and float format, so the same input gives the same bytes."""
    text = yaml.safe_dump({"object_list": requests["object_list"]}, sort_keys=False, default_flow_style=False)
    path = Path(path)
    try:
        return atomic_write_text(path, text)
    except OSError as exc:
        raise WorkbookError(f"cannot write the requests ({exc.strerror})", file=path) from None


def card_matches_catalogue(card, catalogue) -> None:
    """The model must know the catalogue's objects (its card's classes)."""
    missing = [n for n in catalogue.names if n not in card["classes"]]
    if missing:
        raise WorkbookError(f"the model was trained on {card['classes']}, not on {missing}: capture and train "
                            "for this catalogue (python -m workbook capture --catalogue ...; train)",
                            file=catalogue.path)

