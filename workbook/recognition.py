"""Stage 7: recognise the objects and write pick-and-place requests.

    rec = recognize(cloud)                      # perceive, then classify each cluster
    requests = plan_requests(rec, pick_list, boxes, test_scene_num)
    write_requests(requests, "out/output_3.yaml")

Each cluster gets the model's label and a confidence: the softmax of the
SVC's per-class scores, which scikit-learn builds from its one-vs-one votes
(a score in [0, 1], not a calibrated probability). The pick pose is the cluster's centroid (the centre of its raw
points, metres, world frame); the place pose is a slot above the box of the
item's group, so that successive objects do not land on one another.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from .classifier import DEFAULT_MODEL, UNKNOWN, colour_part, load_model, nearest_reference
from .errors import WorkbookError
from .features import FeatureConfig, features_of
from .perception import PerceptionParams, perceive
from .yamlio import atomic_write_text, load_yaml

IDENTITY = (0.0, 0.0, 0.0, 1.0)
SLOT_MARGIN = 0.08  # metres between the outer place slots and a box's walls


@dataclass
class Recognition:
    """`labels` (K,) object names (or UNKNOWN), `confidence` (K,),
    `centroids` (K, 3) metres, one per cluster of `perception` (a
    PerceptionResult)."""

    labels: list
    confidence: np.ndarray
    centroids: np.ndarray
    perception: object
    classes: list = field(default_factory=list)
    novelty: np.ndarray | None = None   # (K,) distance of the unknown-object test (see label_clusters)


@functools.lru_cache(maxsize=4)
def _default_model(key: str, features: FeatureConfig):
    """The default model, loaded once per feature configuration (not per frame)."""
    return load_model(DEFAULT_MODEL, features)


def model_and_card(model=None, card=None, features: FeatureConfig | None = None) -> tuple:
    """(model, card): the ones given, or the default model (loaded once) if
    `model` is None. A model without its card is refused."""
    features = features or FeatureConfig()
    if model is None:
        return _default_model(features.key(), features)
    if card is None:
        raise WorkbookError("a model needs its card (load both with classifier.load_model)", field="card")
    return model, card


def _softmax(values: np.ndarray) -> np.ndarray:
    z = values - values.max(axis=1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=1, keepdims=True)


def label_clusters(clusters, model=None, card=None, features: FeatureConfig | None = None) -> tuple:
    """(labels (K,), confidence (K,), novelty (K,)) for a list of clusters.
    The SVM gives the label and, through the softmax of its class scores,
    the confidence; when the card holds an unknown-object test (see
    classifier.fit_novelty), a cluster whose colours are farther than its
    threshold from every reference view of that class is labelled
    UNKNOWN instead. `novelty` is that distance (NaN without the test)."""
    features = features or FeatureConfig()
    model, card = model_and_card(model, card, features)
    classes = list(card["classes"])
    if not clusters:
        return [], np.zeros(0), np.zeros(0)
    X = features_of(clusters, features)
    scores = np.atleast_2d(model.decision_function(X))
    if scores.shape[1] == 1:  # two classes: one decision value
        scores = np.hstack([-scores, scores])
    probs = _softmax(scores)
    best = probs.argmax(axis=1)
    labels = [classes[i] for i in best]
    novelty = np.full(len(best), np.nan)
    test = card.get("novelty")
    if test is not None and "reference" in test:
        novelty = nearest_reference(colour_part(X, features), best, test["reference"], test["labels"])
        labels = [UNKNOWN if d > test["threshold"] else label for label, d in zip(labels, novelty)]
    return labels, probs[np.arange(len(best)), best], novelty


def recognize(cloud, model=None, card=None, params: PerceptionParams | None = None,
              features: FeatureConfig | None = None) -> Recognition:
    """Perceive `cloud`, then label each cluster with the model (default:
    models/default.skops); see `label_clusters`."""
    features = features or FeatureConfig()
    model, card = model_and_card(model, card, features)
    result = perceive(cloud, params, features)
    labels, confidence, novelty = label_clusters(result.clusters, model, card, features)
    return Recognition(labels, confidence, result.centroids if result.clusters else np.zeros((0, 3)), result,
                       list(card["classes"]), novelty)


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
    """Match each pick-list item, in order, to a recognised cluster (the most
    confident one with its label, each cluster used once). Returns
    {"object_list": [...] in the original's layout, "not_found": [names]}."""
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
        i = max(candidates, key=lambda c: rec.confidence[c])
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


def load_requests(path) -> list:
    """The `object_list` of a requests file, checked: each entry has
    test_scene_num, arm_name, object_name, pick_pose and place_pose."""
    data = load_yaml(path)
    if not isinstance(data, dict) or not isinstance(data.get("object_list"), list):
        raise WorkbookError("expected a mapping with an object_list", file=path)
    out = []
    for i, entry in enumerate(data["object_list"]):
        where = f"object_list[{i}]"
        line = entry.line() if hasattr(entry, "line") else None
        if not isinstance(entry, dict):
            raise WorkbookError("expected a mapping", file=path, field=where, line=line)
        for key in ("test_scene_num", "arm_name", "object_name", "pick_pose", "place_pose"):
            if key not in entry:
                raise WorkbookError(f"missing {key}", file=path, field=where, line=line)
        try:
            pick = [float(entry["pick_pose"]["position"][k]) for k in "xyz"]
            place = [float(entry["place_pose"]["position"][k]) for k in "xyz"]
        except (KeyError, TypeError, ValueError):
            raise WorkbookError("expected pick_pose and place_pose with position {x, y, z}", file=path,
                                field=where, line=line) from None
        out.append({**entry, "pick": np.array(pick), "place": np.array(place)})
    return out


ORIGINAL_PASS = {1: 1.0, 2: 0.8, 3: 0.75}
ORIGINAL_TOLERANCE = 0.03 ** 0.5  # metres: the original passed a squared distance under 0.03 m^2
STRICT_TOLERANCE = 0.02


def grade(path, world, seed: int = 0, catalogue=None, pick_list=None) -> dict:
    """Compare a requests file with the ground truth of `world`: for each
    pick-list item, whether it was requested, whether the named object is
    the one at the pick pose, whether the arm and box match its group, and
    the pick pose's distance (m) from the centre of the object's visible
    points (rendered with `seed`)."""
    from .camera import frame_to_cloud
    from .scene import build_scene
    from .worlds import load_pick_list, load_world
    world_spec = load_world(world)
    requests = load_requests(path)
    pick_list = load_pick_list(pick_list if pick_list is not None else world_spec.test_scene_num)
    boxes = {b.group: b for b in world_spec.boxes}
    with build_scene(world_spec, catalogue) as scene:
        cloud = frame_to_cloud(scene.camera().render(seed=seed))
    centres = {n: cloud.centre_of(n) for n, k in cloud.label_counts().items() if k}
    rows = []
    by_name = {r["object_name"]: r for r in requests}
    for item in pick_list.items:
        r = by_name.get(item.name)
        row = {"object": item.name, "group": item.group, "requested": r is not None}
        if r is not None and centres:
            nearest = min(centres, key=lambda n: np.linalg.norm(centres[n] - r["pick"]))
            box = boxes.get(item.group)
            in_box = box is not None and np.all(np.abs(r["place"][:2] - np.array(box.position[:2]))
                                                 <= np.array(box.size[:2]) / 2)
            error = float(np.linalg.norm(r["pick"] - centres[item.name])) if item.name in centres else None
            arm_correct = box is not None and r["arm_name"] == box.arm
            close = error is not None and nearest == item.name
            row.update(label_correct=nearest == item.name, arm_correct=arm_correct, box_correct=bool(in_box),
                       pick_error_cm=None if error is None else round(100 * error, 2),
                       original_pass=close and error < ORIGINAL_TOLERANCE,
                       strict_pass=close and error <= STRICT_TOLERANCE and arm_correct and bool(in_box))
        rows.append(row)
    n = len(rows)
    summary = {"items": n, "requested": sum(r["requested"] for r in rows),
               "original_score": sum(r.get("original_pass", False) for r in rows) / n if n else 0.0,
               "strict_score": sum(r.get("strict_pass", False) for r in rows) / n if n else 0.0,
               "original_bar": ORIGINAL_PASS.get(world_spec.test_scene_num)}
    return {"world": world_spec.name, "file": str(path), "rows": rows, "summary": summary}


def card_matches_catalogue(card, catalogue) -> None:
    """The model must know the catalogue's objects."""
    missing = [n for n in catalogue.names if n not in card["classes"]]
    if missing:
        raise WorkbookError(f"the model was trained on {card['classes']}, not on {missing}: capture and train "
                            "for this catalogue (python -m workbook capture --catalogue ...; train)",
                            file=catalogue.path)

