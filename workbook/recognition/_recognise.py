"""Stage 7: recognise the objects and write pick-and-place requests.

    rec = recognize(cloud)                      # perceive, then classify each cluster
    requests = plan_requests(rec, pick_list, boxes, test_scene_num)
    write_requests(requests, "out/output_3.yaml")

Each cluster gets the model's label and, as its confidence, the SVM's
margin (`workbook.learning.svm_margins`): the smallest of the winning
class's one-against-one decision values, about 1 or more for a cluster as
clearly on its class's side as the training views, near 0 or below when
another class nearly won (a distance in the SVM's units, not a
probability). Fragments (small pieces
segmentation cut off an object) first join their object's cluster or are
dropped (`workbook.recognition`). The pick pose is the cluster's centroid
(the centre of its raw points, metres, world frame); the place pose is a
slot above the box of the item's group, so that successive objects do not
land on one another. A requests file is read back (`load_requests`) and
graded one to one (`grade`): the k-th pick-list item naming an object is
answered by the k-th request naming it, each request's pick pose points at
the physical object (instance, e.g. `soap#2`) whose visible points' centre
is nearest it, and one physical object answers one request only.
"""
from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import yaml

from ..sim import Camera, frame_to_cloud, build_scene
from ..learning import card_path, UNKNOWN, Classifier, load_model
from ..world import Catalogue, load_catalogue, load_world, world_pick_list
from ..base import (DEFAULT_MODEL, WorkbookError, excerpt, NAME_RULE, is_number, object_of, valid_name,
    atomic_write_text, load_yaml)
from ..geometry import Cloud
from ..perception import FeatureConfig, GridNormals, PerceptionParams, PerceptionResult, perceive
from ._fragments import JOINED, FragmentRule, find_fragments, join_clouds

IDENTITY = (0.0, 0.0, 0.0, 1.0)
SLOT_MARGIN = 0.08  # metres between the outer place slots and a box's walls


@dataclass
class Recognition:
    """`labels` (K,) object names (or UNKNOWN), `confidence` (K,) the SVM's margin for each,
    `centroids` (K, 3) metres, world frame, one per cluster of `perception`
    (what perception found: its `clusters` and `centroids`); `classes` the
    classifier's objects; `novelty` (K,) the unknown-object test's distance
    (NaN without the test; see Classifier.label_features). `fragments`:
    the clusters segmentation found that were no objects (see
    workbook.recognition), each {points, label, fate ("joined" or "dropped"),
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
    workbook.recognition); the joined clusters labelled again. `rec` itself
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
    grown = [k for k, i in enumerate(keep) if len(clusters[k]) > len(seen.clusters[i])]
    again = classifier.label([clusters[k] for k in grown])
    labels, confidence, novelty = [rec.labels[i] for i in keep], rec.confidence[keep], rec.novelty[keep]
    for n, k in enumerate(grown):
        labels[k], confidence[k], novelty[k] = again[0][n], again[1][n], again[2][n]
    records = [{"points": len(seen.clusters[i]), "label": rec.labels[i], "fate": fate[i],
                "into": int(new_index[i]) if fate[i] == JOINED else None,
                "centroid": [round(float(v), 4) for v in seen.centroids[i]]} for i in range(len(fate)) if fate[i]]
    point_labels = seen.labels if not len(seen.labels) else new_index[np.where(seen.labels >= 0, seen.labels, -1)]
    perception = replace(seen, clusters=clusters, centroids=centroids, tables=[seen.tables[i] for i in keep],
                         labels=point_labels)
    return Recognition(labels, confidence, centroids, perception, rec.classes, novelty, records)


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


ORIGINAL_PASS = {1: 1.0, 2: 0.8, 3: 0.75}
ORIGINAL_TOLERANCE = 0.03 ** 0.5  # metres: the original passed a squared distance under 0.03 m^2
STRICT_TOLERANCE = 0.02
REQUEST_KEYS = ("test_scene_num", "arm_name", "object_name", "pick_pose", "place_pose")
MAX_REQUESTS = 100
MAX_POSITION = 20.0   # metres from the world's origin


def _request_pose(path, entry, key, where) -> np.ndarray:
    """(3,) the position of entry[key] = {position: {x, y, z}, orientation:
    {x, y, z, w}}, every number checked (finite, within MAX_POSITION m; a
    quaternion's components in [-1, 1], not all zero)."""
    pose = entry[key]
    line = entry.line(key) if hasattr(entry, "line") else None
    if not isinstance(pose, dict) or set(pose) != {"position", "orientation"}:
        raise WorkbookError("expected {position: {x, y, z}, orientation: {x, y, z, w}}", file=path,
                            field=f"{where}.{key}", line=line)
    out = {}
    for part, names, bound in (("position", "xyz", MAX_POSITION), ("orientation", "xyzw", 1.0)):
        value = pose[part]
        part_line = pose.line(part) if hasattr(pose, "line") else line
        if not isinstance(value, dict) or set(value) != set(names):
            raise WorkbookError(f"expected a mapping of {', '.join(names)}, got {excerpt(value)}", file=path,
                                field=f"{where}.{key}.{part}", line=part_line)
        for n in names:
            if not is_number(value[n]) or abs(value[n]) > bound:
                raise WorkbookError(f"expected a number in [-{bound:g}, {bound:g}], got {excerpt(value[n])}",
                                    file=path, field=f"{where}.{key}.{part}.{n}",
                                    line=value.line(n) if hasattr(value, "line") else part_line)
        out[part] = np.array([float(value[n]) for n in names])
    if not np.any(out["orientation"]):
        raise WorkbookError("expected a unit quaternion, got all zeros", file=path,
                            field=f"{where}.{key}.orientation", line=line)
    return out["position"]


def load_requests(path, catalogue=None, test_scene_num: int | None = None) -> list:
    """The `object_list` of a requests file, every field checked: each entry
    has exactly test_scene_num (a whole number; `test_scene_num` if given),
    arm_name (left or right), object_name (a name; one in `catalogue` if
    given; a name may come more than once, for a world that holds several
    of one object), pick_pose and place_pose (see _request_pose).
    Returns the entries with "pick" and "place" positions (3,) in metres."""
    data = load_yaml(path)
    if not isinstance(data, dict) or not isinstance(data.get("object_list"), list):
        raise WorkbookError("expected a mapping with an object_list", file=path)
    if len(data["object_list"]) > MAX_REQUESTS:
        raise WorkbookError(f"expected at most {MAX_REQUESTS} requests, got {len(data['object_list'])}",
                            file=path, field="object_list", line=data.line("object_list"))
    out = []
    for i, entry in enumerate(data["object_list"]):
        where = f"object_list[{i}]"
        line = entry.line() if hasattr(entry, "line") else data.line("object_list")
        if not isinstance(entry, dict):
            raise WorkbookError(f"expected a mapping, got {excerpt(entry)}", file=path, field=where, line=line)
        for key in REQUEST_KEYS:
            if key not in entry:
                raise WorkbookError(f"missing {key}", file=path, field=where, line=line)
        extra = [k for k in entry if k not in REQUEST_KEYS]
        if extra:
            raise WorkbookError(f"unexpected key {excerpt(extra[0])}; expected {', '.join(REQUEST_KEYS)}",
                                file=path, field=where, line=entry.line(extra[0]))
        num = entry["test_scene_num"]
        if isinstance(num, bool) or not isinstance(num, int) or (test_scene_num is not None and num != test_scene_num):
            expected = f"{test_scene_num}, the world's" if test_scene_num is not None else "a whole number"
            raise WorkbookError(f"expected {expected}, got {excerpt(num)}", file=path,
                                field=f"{where}.test_scene_num", line=entry.line("test_scene_num"))
        if entry["arm_name"] not in ("left", "right"):
            raise WorkbookError(f"expected left or right, got {excerpt(entry['arm_name'])}", file=path,
                                field=f"{where}.arm_name", line=entry.line("arm_name"))
        name = entry["object_name"]
        if not valid_name(name):
            raise WorkbookError(f"expected an object name ({NAME_RULE}), got {excerpt(name)}", file=path,
                                field=f"{where}.object_name", line=entry.line("object_name"))
        if catalogue is not None and name not in catalogue:
            raise WorkbookError(f"unknown object {name!r}: not in catalogue {catalogue.path}", file=path,
                                field=f"{where}.object_name", line=entry.line("object_name"))
        pick = _request_pose(path, entry, "pick_pose", where)
        place = _request_pose(path, entry, "place_pose", where)
        out.append({**entry, "pick": pick, "place": place})
    return out


def _claims(requests, centres: dict) -> tuple:
    """For each request (entries with "pick" (3,) m), the instance whose
    visible centre is nearest its pick pose (None if nothing is visible),
    and whether it claims that instance: of the requests nearest one
    instance, the one nearest its centre does (ties: the first)."""
    if not centres or not requests:
        return [None] * len(requests), [False] * len(requests)
    names = list(centres)
    d = np.linalg.norm(np.array([r["pick"] for r in requests])[:, None] - np.array(list(centres.values()))[None],
                       axis=2)                                  # (requests, instances) metres
    nearest = d.argmin(axis=1)
    claims = [bool(i == min(np.flatnonzero(nearest == nearest[i]), key=lambda j: d[j, nearest[j]]))
              for i in range(len(requests))]
    return [names[k] for k in nearest], claims


def _row(item, request, instance, claims, centres, boxes) -> dict:
    """A grade row: the pick-list item, and its request judged (see `grade`)."""
    row = {"object": item.name, "group": item.group, "requested": request is not None}
    if request is None or instance is None:
        return row
    box = boxes.get(item.group)
    in_box = bool(box is not None and np.all(np.abs(request["place"][:2] - np.array(box.position[:2]))
                                             <= np.array(box.size[:2]) / 2))
    mine = [n for n in centres if object_of(n) == item.name]   # the named object's instances in view
    error = None
    if mine:
        target = instance if instance in mine else min(mine, key=lambda n: np.linalg.norm(centres[n] - request["pick"]))
        error = float(np.linalg.norm(request["pick"] - centres[target]))
    arm_correct = box is not None and request["arm_name"] == box.arm
    close = object_of(instance) == item.name and claims and error is not None
    row.update(instance=instance, label_correct=object_of(instance) == item.name, arm_correct=arm_correct,
               box_correct=in_box, answered_twice=not claims,
               pick_error_cm=None if error is None else round(100 * error, 2),
               original_pass=bool(close and error < ORIGINAL_TOLERANCE),
               strict_pass=bool(close and error <= STRICT_TOLERANCE and arm_correct and in_box))
    return row


def grade(path, world, seed: int = 0, catalogue=None, pick_list=None) -> dict:
    """Compare a requests file with the ground truth of `world`: for each
    pick-list item, whether it was requested (the k-th item naming an object
    by the k-th request naming it), which physical object (instance) the
    pick pose points at (`instance`: the one whose visible points' centre,
    rendered with `seed`, is nearest), whether that is the named object and
    no other request's (`answered_twice`: a nearer request claimed it), whether
    the arm and box match its group, and the pick pose's distance (cm) from
    the centre of the named object's instance it points at (or its nearest)."""
    catalogue = catalogue if isinstance(catalogue, Catalogue) else load_catalogue(catalogue)
    world_spec = load_world(world)
    pick_list = world_pick_list(world_spec, catalogue, pick_list)
    requests = load_requests(path, catalogue, world_spec.test_scene_num)
    boxes = {b.group: b for b in world_spec.boxes}
    with build_scene(world_spec, catalogue) as scene:
        cloud = frame_to_cloud(Camera.from_scene(scene).render(seed=seed))
    centres = {n: cloud.centre_of(n) for n, k in cloud.label_counts().items() if k}
    instances, claims = _claims(requests, centres)
    queues = {}
    for k, r in enumerate(requests):
        queues.setdefault(r["object_name"], []).append(k)
    rows = []
    for item in pick_list.items:
        k = queues[item.name].pop(0) if queues.get(item.name) else None
        rows.append(_row(item, None if k is None else requests[k], None if k is None else instances[k],
                         k is not None and claims[k], centres, boxes))
    n = len(rows)
    summary = {"items": n, "requested": sum(r["requested"] for r in rows),
               "original_score": sum(r.get("original_pass", False) for r in rows) / n if n else 0.0,
               "strict_score": sum(r.get("strict_pass", False) for r in rows) / n if n else 0.0,
               "original_bar": ORIGINAL_PASS.get(world_spec.test_scene_num)}
    return {"world": world_spec.name, "file": str(path), "rows": rows, "summary": summary}


def card_matches_catalogue(card, catalogue) -> None:
    """The model must know the catalogue's objects (its card's classes)."""
    missing = [n for n in catalogue.names if n not in card["classes"]]
    if missing:
        raise WorkbookError(f"the model was trained on {card['classes']}, not on {missing}: capture and train "
                            "for this catalogue (python -m workbook capture --catalogue ...; train)",
                            file=catalogue.path)

