"""The requests file (`output_N.yaml`) read back, every field checked, and graded.

    entries = load_requests("out/output_3.yaml", catalogue, 3)
    report = grade("out/output_3.yaml", 3)     # against the world's ground truth

Grading matches one to one: the k-th pick-list item that names an object
is answered by the k-th request that names it; each request's pick pose
points at the physical object (instance, e.g. `soap#2`) whose visible
points' centre is nearest it; and one physical object answers one request
only (of the requests pointing at one, the nearest claims it).
"""
from __future__ import annotations

import numpy as np

from .camera import Camera, frame_to_cloud
from .catalogue import Catalogue, load_catalogue
from .errors import WorkbookError, excerpt
from .fields import NAME_RULE, is_number, valid_name
from .scene import build_scene
from .worlds import load_world, object_of, world_pick_list
from .yamlio import load_yaml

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
