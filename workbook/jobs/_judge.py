"""The physics judge: whether the objects rest on a table or in a box, and what a pick did to its neighbours."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pybullet as pb

from ..base import object_of
from ..manipulation import Failure, FailureKind, PickParams, inside_box


TOPPLE_ANGLE = np.radians(45.0)   # a neighbour whose own up axis turns more than this during a pick has toppled


def up_axes(scene) -> dict:
    """name -> (3,) each object's own z axis in the world frame, from the physics."""
    return {n: np.array(pb.getMatrixFromQuaternion(scene.object_pose(n)[1])).reshape(3, 3)[:, 2] for n in scene.bodies}


def disturbed(scene, resting: set, ups: dict, picked, params: PickParams = PickParams()) -> list:
    """What a pick did to the neighbours of `picked` (the true name of the
    object it was for), judged from the physics after it (once settled, see
    `_pick_watched`): failures
    (`failures.Failure`) for the objects that rested on a table before it
    (`resting`, see `on_tables`) and now rest on none and lie in no box
    (KNOCKED_NEIGHBOUR), then for those still on it whose own up axis
    turned by more than TOPPLE_ANGLE from `ups` (name -> (3,), see `up_axes`)
    (TOPPLED_NEIGHBOUR). Empty when none was disturbed."""
    knocked = sorted((set(knocked_off(scene, params)) & resting) - {picked})
    now = up_axes(scene)
    on = set(on_tables(scene, params))
    toppled = sorted(n for n in (on & resting) - {picked}
                     if np.arccos(np.clip(now[n] @ ups[n], -1.0, 1.0)) > TOPPLE_ANGLE)
    return ([Failure(FailureKind.KNOCKED_NEIGHBOUR, ", ".join(knocked))] if knocked else []) + \
        ([Failure(FailureKind.TOPPLED_NEIGHBOUR, ", ".join(toppled))] if toppled else [])


def settle(scene, params: PickParams = PickParams(), every: int = 24) -> int:
    """Step the physics until every object is at rest: at least
    `params.settle_steps` time steps, then until, at `every`-step checks, no
    object moves faster than `params.rest_speed` (m/s) or turns faster than
    `params.rest_spin` (rad/s) at two checks in a row, or
    `params.settle_max_steps` steps in all. Counts of simulated steps bound
    it, never the wall clock. Returns the steps taken."""
    min_steps, max_steps = params.settle_steps, params.settle_max_steps
    scene.step_n(min_steps)
    steps, still = min_steps, 0
    while steps < max_steps and still < 2:
        moving = False
        for body in scene.bodies.values():
            v, w = pb.getBaseVelocity(body, physicsClientId=scene.client)
            if np.linalg.norm(v) > params.rest_speed or np.linalg.norm(w) > params.rest_spin:
                moving = True
                break
        still = 0 if moving else still + 1
        if still < 2:
            n = min(every, max_steps - steps)
            scene.step_n(n)
            steps += n
    return steps


def judge_run(scene, results, params: PickParams = PickParams()) -> tuple:
    """Judge the requests of a run from the physics once everything has
    settled (see `settle`): `results` is a list of (PickRecord, the true name
    of the object its request was matched to, the box of that object's true
    group). A record is placed when that object rests inside that box (see
    `picker.inside_box`); one physical object satisfies one request only: the
    request that named it rightly claims it first, then the others in order,
    and a later claim is reported, not counted. Returns (the records judged,
    a tuple in the order of `results`, the settle steps taken)."""
    steps = settle(scene, params)
    order = sorted(range(len(results)), key=lambda i: results[i][0].object != object_of(results[i][1]))   # stable
    rows, claimed = [None] * len(results), set()
    for i in order:
        record, true_name, right_box = results[i]
        inside = bool(true_name in scene.bodies and right_box is not None
                      and inside_box(scene.object_pose(true_name)[0], right_box))
        placed, failure, history = inside and true_name not in claimed, record.failure, record.history
        if placed:
            claimed.add(true_name)
            failure = None
        elif inside:
            failure = Failure(FailureKind.COUNTED_ELSEWHERE, true_name)
        elif failure is None:
            failure = Failure(FailureKind.NOT_IN_BOX)
        if record.disturbed:            # a pick that knocked off or toppled a neighbour failed, wherever its object is
            if failure is not None:
                history = history + (failure,)
            failure = record.disturbed[0]
        rows[i] = replace(record, placed=placed, failure=failure, history=history)
    return tuple(rows), steps


def _contacts(scene, body, depth: float) -> set:
    """Bodies touching `body` (contact distance at most `depth` m) after the last physics step."""
    return {c[2] for c in pb.getContactPoints(bodyA=body, physicsClientId=scene.client) if c[8] <= depth}


def on_tables(scene, params: PickParams = PickParams()) -> list:
    """Objects resting on a table (sorted names), from the physics' contacts
    (within `params.contact_distance`) after the last step: touching a table
    and not the floor, or resting on such an object (a pile is followed down
    to the table). Objects inside a box are not on a table."""
    tables = {b for name, b in scene.static.items() if name.startswith("table:")}
    floor = scene.static.get("floor")
    touching = {name: _contacts(scene, body, params.contact_distance) for name, body in scene.bodies.items()}
    body_name = {body: name for name, body in scene.bodies.items()}
    boxed = {name for name in scene.bodies
             if any(inside_box(scene.object_pose(name)[0], b) for b in scene.world.boxes)}
    candidates = {name for name, t in touching.items() if floor not in t and name not in boxed}
    on = {name for name in candidates if touching[name] & tables}
    for _ in range(len(candidates)):                 # follow piles down: at most one object more per round
        more = {name for name in candidates - on if {body_name.get(b) for b in touching[name]} & on}
        if not more:
            break
        on |= more
    return sorted(on)


def knocked_off(scene, params: PickParams = PickParams()) -> list:
    """Objects (sorted names) neither inside a box nor resting on a table
    (see `on_tables`): on the floor, against a table's leg or edge but not
    on its top, on a box's rim, or still in the hand. Judged from PyBullet's
    contacts, not from bounding boxes (a box lying on its side reaches
    below the table top while it lies on it)."""
    on = set(on_tables(scene, params))
    return sorted(name for name in scene.bodies
                  if name not in on and not any(inside_box(scene.object_pose(name)[0], b) for b in scene.world.boxes))
