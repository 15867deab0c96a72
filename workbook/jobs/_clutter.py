"""Seeded random clutter: how recognition fares as objects hide each other,
and how the PR2 picks them.

    records = run_clutter(scenes=50, seed=0)      # one record per placed object
    table = accuracy_by_visibility(records)
    summary = run_clutter_picks(scenes=6)         # the same scenes, picked and placed

Each scene holds 3 to 8 catalogue objects at random places and yaws on the
main table (a quarter of them lying on a side), placed one by one so that no
two interpenetrate or come closer than `CLEARANCE` (as in the test worlds:
Euclidean clustering cannot split objects that touch), then settled by
physics. Seen from the robot, near objects still hide far ones. An object's **visible fraction**
is the number of its pixels in the scene's segmentation buffer over the
number it has when rendered alone from the same camera. Each scene is
perceived and recognised as a test world is; an object counts as labelled
correctly when the cluster made mostly of its points gets its name.

The pick experiment (`clutter_pick_scene`) uses the ground truth only to
judge: which objects the open gripper could take as they lie, and within
reach, and whether each ended in the right box.
"""
from __future__ import annotations

import warnings
from collections import Counter

import numpy as np
import pybullet as pb

from ..sim import (NO_NOISE, Camera, Robot, frame_to_cloud, shape_vertices, aabb_corners, build_scene, object_body,
    object_shapes)
from ..learning import CaptureConfig, chunk_scene, random_pose, load_model
from ..world import Catalogue, load_catalogue, PickItem, PickList, Placement, load_world
from ..base import DEFAULT_MODEL, WorkbookError, Backend, exit_with_parent, worker_path
from ..geometry import footprint, rpy_matrix
from ..manipulation import FailureKind, Grasp, tool_frame, PickParams
from ..perception import match_clusters
from ..recognition import recognize
from ._sorting import run_scene

VISIBILITY_BINS = (0.0, 0.25, 0.5, 0.75, 1.0001)
CLEARANCE = 0.025  # metres kept free between objects, as in the test worlds, so clusters can separate
FAMILIES = ("spread", "close")   # the series' families: CLEARANCE apart, or CLOSE_GAPS apart
CLOSE_GAPS = (0.0, 0.015)        # metres: the close family's gaps to the nearest neighbour are drawn from this


def _clash(scene, body, others, distance: float) -> bool:
    """Whether `body` comes within `distance` m of any of `others` (body ids)."""
    return any(pb.getClosestPoints(body, other, distance, physicsClientId=scene.client) for other in others)


def _gap(scene, body, others, reach: float = 0.5) -> float:
    """The smallest distance (m) between `body` and any of `others` (body ids),
    negative when they overlap; `reach` (m) when none is nearer."""
    return min((c[8] for other in others
                for c in pb.getClosestPoints(body, other, reach, physicsClientId=scene.client)), default=reach)


def _slide_to_gap(scene, body, others, anchor, gap: float, steps: int = 12) -> bool:
    """Slide `body` horizontally towards the point `anchor` (3,) m until its
    gap to the nearest of `others` is `gap` (m). The distance between convex
    shapes changes by at most the distance moved, so each step (the gap still
    to close) never overshoots into an overlap; at most `steps` steps (a
    count). Returns whether it ended within 1 mm of `gap`."""
    position, quat = pb.getBasePositionAndOrientation(body, physicsClientId=scene.client)
    position = np.array(position)
    toward = np.asarray(anchor, float)[:2] - position[:2]
    toward /= max(np.linalg.norm(toward), 1e-9)
    d = _gap(scene, body, others)
    for _ in range(steps):
        if abs(d - gap) < 5e-4:
            break
        position[:2] += (d - gap) * toward
        pb.resetBasePositionAndOrientation(body, position.tolist(), quat, physicsClientId=scene.client)
        d = _gap(scene, body, others)
    return bool(-1e-4 <= d and abs(d - gap) < 1e-3)


def _place(scene, specs, rng, family: str = "spread", tries: int = 40):
    """Spawn the objects one by one at random free poses; returns the names
    placed. `spread`: each at a random place at least `CLEARANCE` from the
    others. `close`: the first at a random place; each next one drawn at a
    free pose (as for `spread`) and let come to rest, then slid towards a
    random object already placed until its gap to the nearest one is a gap
    drawn from `CLOSE_GAPS` (0 is touching)."""
    config = CaptureConfig(region_x=(0.42, 0.75), region_y=(-0.38, 0.38))
    table_top = scene.world.tables["main"].height
    placed = {}
    for spec in specs:
        shapes = object_shapes(scene.client, spec)
        for _ in range(tries):
            origin, quat = random_pose(rng, spec, config, table_top)
            rpy = pb.getEulerFromQuaternion(quat)
            body = object_body(scene.client, spec, Placement(spec.name, (*origin, rpy[2], rpy[0], rpy[1])), shapes)
            ok = not _clash(scene, body, placed.values(), CLEARANCE)
            if ok and family == "close":
                scene.step(0.5)      # let it come to rest first (an object stood on its end topples), then slide
                pb.resetBaseVelocity(body, [0, 0, 0], [0, 0, 0], physicsClientId=scene.client)
            if ok and family == "close" and placed:
                gap = float(rng.uniform(*CLOSE_GAPS))
                anchor = list(placed.values())[int(rng.integers(len(placed)))]
                centre = pb.getBasePositionAndOrientation(anchor, physicsClientId=scene.client)[0]
                ok = _slide_to_gap(scene, body, list(placed.values()), centre, gap)
                xy = np.array(pb.getBasePositionAndOrientation(body, physicsClientId=scene.client)[0][:2])
                ok = ok and config.region_x[0] - 0.05 <= xy[0] <= config.region_x[1] + 0.05 \
                    and abs(xy[1]) <= config.region_y[1] + 0.05
            if ok:
                placed[spec.name] = body
                break
            pb.removeBody(body, physicsClientId=scene.client)
    return placed


def fill_clutter(scene, catalogue: Catalogue, index: int, seed: int, family: str = "spread"):
    """Put scene `index` of the series `seed` of `family` ('spread' or
    'close') into an empty `scene`: 3 to 8 catalogue objects placed one by
    one (see `_place`), adopted as the scene's objects and settled for a
    second. Returns (name -> body id, the scene's random generator, for
    whatever else the scene draws). The close family draws from its own
    seed sequence, so the spread series stays what it was. In a joblib
    worker (clutter and run --clutter), the worker ends if its main process
    is killed (scaleout.exit_with_parent)."""
    exit_with_parent()
    check_family(family)
    words = [seed, index] if family == "spread" else [seed, index, FAMILIES.index(family)]
    rng = np.random.default_rng(np.random.SeedSequence(words))
    count = int(rng.integers(3, min(8, len(catalogue)) + 1))
    names = [catalogue.names[i] for i in rng.choice(len(catalogue), count, replace=False)]
    placed = _place(scene, [catalogue[n] for n in names], rng, family)
    scene.adopt(placed, {n: catalogue[n] for n in placed})
    scene.step(1.0)
    return placed, rng


def check_family(family) -> str:
    """Refuse a clutter family other than those of `FAMILIES` (a WorkbookError naming it)."""
    if family not in FAMILIES:
        raise WorkbookError(f"expected a clutter family, one of {', '.join(FAMILIES)}, got {family!r}",
                            field="family")
    return family


def nearest_gaps(scene, placed: dict, reach: float = 0.5) -> dict:
    """Each placed object's gap (m) to its nearest neighbour, from the
    scene's geometry as it stands (PyBullet's closest points; negative:
    overlapping): name -> metres."""
    return {name: _gap(scene, body, [b for n, b in placed.items() if n != name], reach)
            for name, body in placed.items()}


def clutter_scene(index: int, seed: int, catalogue_path=None, model_path=None, details: bool = False,
                  family: str = "spread"):
    """Build, recognise and score scene `index` of the series `seed` of
    `family` ('spread' or 'close').
    Returns one record per placed object: name, visible fraction, label,
    correct, its gap to its nearest neighbour (m, as settled). With `details`, returns (records, {"frame", "cloud",
    "recognition", "matches"}) for a closer look."""
    catalogue = load_catalogue(catalogue_path)
    classifier = load_model(model_path or DEFAULT_MODEL)
    with chunk_scene(catalogue_path) as scene:
        placed, rng = fill_clutter(scene, catalogue, index, seed, family)
        gaps = nearest_gaps(scene, placed)
        camera = Camera.from_scene(scene)
        frame = camera.render(seed=int(rng.integers(2**31)))
        cloud = frame_to_cloud(frame)
        # Visible fraction: pixels in the scene over pixels when alone.
        seen = np.bincount(frame.labels[frame.labels >= 0], minlength=len(scene.labels))
        poses = {n: pb.getBasePositionAndOrientation(b, physicsClientId=scene.client) for n, b in placed.items()}
        alone = np.zeros(len(scene.labels))
        for k, name in enumerate(scene.labels):
            for other, body in placed.items():
                if other != name:
                    pb.resetBasePositionAndOrientation(body, [0, 0, -10], [0, 0, 0, 1], physicsClientId=scene.client)
            corners = aabb_corners(scene, placed[name])
            solo = camera.render(noise=NO_NOISE, window=camera.window_around(corners, margin=0.1))
            alone[k] = np.sum(solo.labels == k)
            for other, body in placed.items():
                pb.resetBasePositionAndOrientation(body, *poses[other], physicsClientId=scene.client)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec = recognize(cloud, classifier)
    matches = match_clusters(rec.perception, cloud)
    label_of, error_of = {}, {}
    for m, label in zip(matches, rec.labels):
        if m.object is not None and m.purity >= 0.5 and m.object not in label_of:
            label_of[m.object], error_of[m.object] = label, m.centroid_error
    records = []
    for k, name in enumerate(scene.labels):
        fraction = float(seen[k] / alone[k]) if alone[k] else 0.0
        label = label_of.get(name)
        records.append({"scene": index, "family": family, "object": name,
                        "visible": round(min(fraction, 1.0), 4), "gap": round(float(gaps[name]), 4),
                        "label": label, "correct": label == name,
                        "pick_error": None if name not in error_of else round(error_of[name], 4)})
    if details:
        return records, {"frame": frame, "cloud": cloud, "recognition": rec, "matches": matches}
    return records


def run_clutter(scenes: int = 50, seed: int = 0, catalogue=None, model=None, workers: int = -1,
                progress: bool = False, backend=None, family: str = "spread") -> list:
    """All records of `scenes` scenes of the series `seed` of `family`
    ('spread' or 'close'), in scene order,
    the scenes run on `backend` (a `scaleout.Backend`; default: `workers`
    joblib processes here)."""
    if not (isinstance(scenes, int) and scenes >= 1):
        raise WorkbookError(f"expected a whole number of scenes >= 1, got {scenes!r}", field="scenes")
    backend = (backend or Backend(workers=workers)).validate()
    catalogue_path = worker_path(catalogue.path if isinstance(catalogue, Catalogue) else catalogue)
    check_family(family)
    tasks = [(i, seed, catalogue_path, worker_path(model), False, family) for i in range(scenes)]
    with backend.session() as run:
        by_scene = dict(run(clutter_scene, tasks, desc="clutter", unit="scene", progress=progress))
    return [r for i in range(scenes) for r in by_scene[i]]


def accuracy_by_visibility(records, bins=VISIBILITY_BINS) -> list:
    """Rows of {from, to, objects, correct, accuracy} per visibility bin, then
    one row for every object at least 50% visible."""
    visible = np.array([r["visible"] for r in records])
    correct = np.array([r["correct"] for r in records])
    rows = []
    for lo, hi in zip(bins[:-1], bins[1:]):
        m = (visible >= lo) & (visible < hi)
        rows.append({"from": lo, "to": min(hi, 1.0), "objects": int(m.sum()), "correct": int(correct[m].sum()),
                     "accuracy": float(correct[m].mean()) if m.any() else None})
    m = visible >= 0.5
    rows.append({"from": 0.5, "to": 1.0, "objects": int(m.sum()), "correct": int(correct[m].sum()),
                 "accuracy": float(correct[m].mean()) if m.any() else None, "summary": True})
    return rows


def pick_pose_accuracy(records, tolerance: float = 0.02, visible: float = 0.5) -> dict:
    """Of the objects at least `visible` visible and labelled right, how many
    have a pick pose (the labelled cluster's centroid) within `tolerance` m of
    the centre of their visible points: {objects, within, share}."""
    right = [r for r in records if r["visible"] >= visible and r["correct"]]
    within = sum(r["pick_error"] is not None and r["pick_error"] <= tolerance for r in right)
    return {"objects": len(right), "within": within, "share": within / len(right) if right else None,
            "tolerance": tolerance}


def true_grasp_axes(spec, quaternion):
    """(narrow horizontal width (m), its direction (3,)) of an object in the
    pose `quaternion`: a mesh's from its own vertices (`footprint`, whatever
    its yaw); a primitive's from its catalogue size: of its three box axes,
    the one nearest vertical is its height."""
    if spec.shape == "mesh":
        shape = footprint(shape_vertices(spec), np.array(pb.getMatrixFromQuaternion(quaternion)).reshape(3, 3))
        return shape.width, shape.width_axis
    # the shape's own frame: the object's, turned by the shape's yaw inside it (see workbook.world)
    R = np.array(pb.getMatrixFromQuaternion(quaternion)).reshape(3, 3) @ rpy_matrix(0.0, 0.0, spec.yaw)
    size = np.asarray(spec.size if spec.shape == "box" else (spec.size[0], spec.size[0], spec.height), float)
    up = int(np.argmax(np.abs(R[2])))
    i = min((i for i in range(3) if i != up), key=lambda i: size[i])
    axis = R[:, i].copy()
    axis[2] = 0.0
    return float(size[i]), axis / max(np.linalg.norm(axis), 1e-9)


def _kinematic_copy(robot: Robot) -> Robot:
    """A copy of `robot` in a PyBullet client of its own (close it with
    `pb.disconnect(copy.client)`), every joint where the robot's is: for
    inverse kinematics that must not touch the scene's physics."""
    copy = Robot.load(pb.connect(pb.DIRECT), base_yaw=robot.base_yaw(), torso=robot.torso())
    for j, state in zip(robot.movable(), pb.getJointStates(robot.body, robot.movable(), physicsClientId=robot.client)):
        pb.resetJointState(copy.body, j, state[0], 0.0, physicsClientId=copy.client)
    return copy


def pickable_objects(scene, sides: dict, poses: dict, boxes: dict, params: PickParams) -> dict:
    """name -> whether the object could be picked as it lies, decided from
    the scene alone before any pick (so every method compared, with or
    without grasp assist, is judged on the same objects): narrow enough for
    the open gripper, and a top grasp at its true place (`poses`: name ->
    (position, quaternion); `boxes`: name -> its AABB) within the reach of
    its arm (`sides`: name -> 'left' or 'right'), one way round or the
    other. The IK is bounded by its own counts and draws its random starts
    from a generator seeded 0. It runs on a kinematic copy of the robot in
    a client of its own, so the scene's physics is never touched: moving
    the scene's arm through the IK's trials and back changed what the picks
    that followed did (close scene 2's sticky notes ended off the table)."""
    robot = _kinematic_copy(scene.robot)
    out = {}
    try:
        for name, side in sides.items():
            origin, quat = poses[name]
            width, closing = true_grasp_axes(scene.specs[name], quat)
            lo, hi = boxes[name]
            target = [origin[0], origin[1], max(hi[2] - params.grasp.depth, lo[2] + params.grasp.finger_clearance)]
            reach = any(robot.ik(side, target, Grasp("top", None, tool_frame([0, 0, -1], sign * closing), width).quaternion,
                                 rng=np.random.default_rng(0)) is not None for sign in (1.0, -1.0))
            out[name] = bool(reach and width <= params.grasp.max_opening)
    finally:
        pb.disconnect(robot.client)
    return out


def clutter_pick_scene(index: int, seed: int, catalogue_path=None, model_path=None, assist: bool = False,
                       params: PickParams = PickParams(), family: str = "spread") -> list:
    """Scene `index` of the clutter series `seed` (the same scenes as
    `clutter_scene`), now with the PR2: objects on the robot's left go to
    the left (red) box, the others to the right (green). Returns one record
    per placed object: whether it was recognised, whether it can be picked
    (narrow enough for the open gripper as it lies, and a top grasp at its
    true place within the named arm's reach) and whether it was placed in
    the right box, judged from the physics. Whether it can be picked is
    decided before the picks (pickable_objects)."""
    catalogue = load_catalogue(catalogue_path)
    classifier = load_model(model_path or DEFAULT_MODEL)
    world = load_world(1)
    world.objects, world.name = [], f"clutter{index}"
    with build_scene(world, catalogue, settle=0.0) as scene:
        placed, _ = fill_clutter(scene, catalogue, index, seed, family)
        groups = {b.arm: b.group for b in world.boxes}
        poses = {n: scene.object_pose(n) for n in placed}
        boxes = {n: pb.getAABB(scene.bodies[n], physicsClientId=scene.client) for n in placed}   # before the run
        items = [PickItem(n, groups["left" if poses[n][0][1] > 0 else "right"]) for n in placed]
        pick_list = PickList(world.test_scene_num, items, path=None)
        sides = {item.name: "left" if item.group == groups["left"] else "right" for item in items}
        pickable = pickable_objects(scene, sides, poses, boxes, params)   # before any pick: the same for every method
        report = run_scene(scene, pick_list=pick_list, classifier=classifier, seed=seed * 1000 + index,
                           assist=assist, params=params)
        rows = {r.object: r for r in report.rows if r.label_correct}
        named = {r.object: r for r in report.rows}        # the request naming each object, labelled right or not
        records = []
        for item in items:
            row = rows.get(item.name)
            records.append({"scene": index, "family": family, "object": item.name, "recognised": row is not None,
                            "pickable": pickable[item.name], "placed": bool(row and row.placed),
                            "failure": row.failure if row else None,
                            "failure_kind": row.failure.kind.name if row and row.failure else None,
                            "knocked_off": item.name in report.knocked_off,
                            # what the pick requested by this name did to its neighbours (judge.disturbed)
                            "disturbed": [str(f) for f in named[item.name].disturbed] if item.name in named else [],
                            "disturbed_kinds": [f.kind.name for f in named[item.name].disturbed]
                            if item.name in named else []})
    return records


def run_clutter_picks(scenes: int = 50, seed: int = 0, *, catalogue=None, model_path=None, assist: bool = False,
                      workers: int = -1, progress: bool = False, backend=None, family: str = "spread") -> dict:
    """Pick-and-place on `scenes` clutter scenes of the series `seed` (run
    on `backend`, a `scaleout.Backend`; default: `workers` joblib processes);
    returns the records and the figure: of the objects recognised and
    pickable, the fraction placed in the right box; how many objects ended
    knocked off the table, and how many picks knocked a neighbour off or
    toppled one (judged from the physics)."""
    if not (isinstance(scenes, int) and scenes >= 1):
        raise WorkbookError(f"expected a whole number of scenes >= 1, got {scenes!r}", field="scenes")
    backend = (backend or Backend(workers=workers)).validate()
    catalogue_path = worker_path(catalogue.path if isinstance(catalogue, Catalogue) else catalogue)
    check_family(family)
    tasks = [(i, seed, catalogue_path, worker_path(model_path), assist, PickParams(), family) for i in range(scenes)]
    with backend.session() as run:
        by_scene = dict(run(clutter_pick_scene, tasks, desc="clutter picks", unit="scene", progress=progress))
    records = [r for i in range(scenes) for r in by_scene[i]]
    return {"scenes": scenes, "seed": seed, "family": family, **pick_figures(records),
            "failures": failures_by_kind(records), "assist": assist, "records": records}


def _kinds(names) -> list:
    """The FailureKinds named (a record keeps its failures' kinds by name, so that it reads back from
    JSON the same); a name that is no kind is an error, not a kind counted as none."""
    return [FailureKind[name] for name in names]


def picks_disturbing(records, kind: FailureKind) -> int:
    """How many of the records' picks disturbed a neighbour as `kind` says
    (KNOCKED_NEIGHBOUR or TOPPLED_NEIGHBOUR): by the kinds of the failures
    in their `disturbed_kinds`, compared as FailureKinds, never as text."""
    return sum(kind in _kinds(r["disturbed_kinds"]) for r in records)


def failures_by_kind(records) -> dict:
    """FailureKind name -> how many records' picks failed so (their
    `failure_kind`), in the enum's order; kinds none failed with are left out."""
    counts = Counter(_kinds(r["failure_kind"] for r in records if r["failure_kind"] is not None))
    return {kind.name: counts[kind] for kind in FailureKind if counts[kind]}


def pick_figures(records) -> dict:
    """run --clutter's figures from its records (clutter_pick_scene's, of
    any scenes, or the same read back from its JSON): objects, recognised,
    pickable (of the recognised), placed of those and the rate, objects
    knocked off the table, picks that knocked a neighbour off or toppled one."""
    eligible = [r for r in records if r["recognised"] and r["pickable"]]
    placed = sum(r["placed"] for r in eligible)
    return {"objects": len(records), "knocked_off": sum(r["knocked_off"] for r in records),
            "picks_knocking_a_neighbour_off": picks_disturbing(records, FailureKind.KNOCKED_NEIGHBOUR),
            "picks_toppling_a_neighbour": picks_disturbing(records, FailureKind.TOPPLED_NEIGHBOUR),
            "recognised": sum(r["recognised"] for r in records), "pickable": len(eligible), "placed": placed,
            "rate": placed / len(eligible) if eligible else 0.0}
