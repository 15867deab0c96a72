"""Notebook 07: one pick request, an entry of output_N.yaml."""
from __future__ import annotations

import numpy as np
import yaml

from ..recognition import place_slot
from ..world import load_world
from ._core import case_seed, ExerciseFailed, passed, refuse_reference, solutions_for

KEYS = ("test_scene_num", "arm_name", "object_name", "pick_pose", "place_pose")


def _pose(position) -> dict:
    x, y, z = (float(v) for v in position)
    return {"position": {"x": x, "y": y, "z": z}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}


def expected_request(test_scene_num, object_name, centroid, box, place) -> dict:
    """The entry `plan_requests` writes (recognition.py), unrounded."""
    return {"test_scene_num": int(test_scene_num), "arm_name": box.arm, "object_name": object_name,
            "pick_pose": _pose(centroid), "place_pose": _pose(place)}


def _cases():
    world = load_world(2)
    rng = np.random.default_rng(case_seed(7))
    return [(world.test_scene_num, name, rng.uniform([0.4, -0.4, 0.65], [0.7, 0.4, 0.8]), box, place_slot(box, k))
            for name, box, k in (("biscuits", world.boxes[0], 0), ("soap2", world.boxes[1], 2))]


def _position(pose, which):
    if not isinstance(pose, dict) or "position" not in pose or "orientation" not in pose:
        raise ExerciseFailed(f"{which} is a mapping with a position and an orientation: "
                             "{'position': {'x': .., 'y': .., 'z': ..}, 'orientation': {'x': .., 'y': .., "
                             "'z': .., 'w': ..}}", "pose_layout")
    p, q = pose["position"], pose["orientation"]
    if not isinstance(p, dict) or not isinstance(q, dict):
        raise ExerciseFailed(f"{which}'s position and orientation are mappings {{x, y, z}} and {{x, y, z, w}} "
                             "(the ROS message's fields), not lists", "pose_as_list")
    if set(p) != {"x", "y", "z"} or set(q) != {"x", "y", "z", "w"}:
        raise ExerciseFailed(f"{which}: the position has keys x, y, z and the orientation x, y, z, w "
                             f"(got {sorted(p)} and {sorted(q)})", "pose_keys")
    return np.array([p["x"], p["y"], p["z"]], float), np.array([q["x"], q["y"], q["z"], q["w"]], float)


def grade_pick_request(fn) -> bool:
    """Grade a learner's `fn(test_scene_num, object_name, centroid, box, place) -> dict`:
    the output_N.yaml entry for one recognised cluster, `centroid` (3,) and
    `place` (3,) in metres in the world frame, `box` a worlds.DropBox (its
    `arm` names the arm). The entry has the keys test_scene_num (int),
    arm_name, object_name, pick_pose (at the centroid) and place_pose (at
    `place`), poses with the identity orientation, all plain Python numbers
    that yaml.safe_dump can write."""
    refuse_reference(fn, *solutions_for("pick_request"))
    for scene, name, centroid, box, place in _cases():
        got = fn(scene, name, centroid.copy(), box, place.copy())
        if not isinstance(got, dict):
            raise ExerciseFailed(f"return a dict with the keys {', '.join(KEYS)}, got a {type(got).__name__}",
                                 "not_a_dict")
        missing = [k for k in KEYS if k not in got]
        if missing:
            raise ExerciseFailed(f"the entry has no {missing[0]!r}: the keys are {', '.join(KEYS)} "
                                 "(the original's names, which its grader reads)", "missing_key")
        if isinstance(got["test_scene_num"], str) or not isinstance(got["test_scene_num"], (int, np.integer)) \
                or got["test_scene_num"] != scene:
            raise ExerciseFailed(f"test_scene_num is the world's number as an int ({scene}), got "
                                 f"{got['test_scene_num']!r}", "scene_num")
        if got["object_name"] != name:
            raise ExerciseFailed(f"object_name is the recognised label ({name!r}), got {got['object_name']!r}",
                                 "object_name")
        other = "right" if box.arm == "left" else "left"
        if got["arm_name"] == box.group:
            raise ExerciseFailed(f"arm_name is the arm that drops into the box ({box.arm!r}), not the box's group "
                                 f"({box.group!r}): take box.arm", "arm_from_group")
        if got["arm_name"] == other:
            raise ExerciseFailed(f"the {box.group} box is on the robot's {box.arm}: arm_name is box.arm, not the "
                                 "other arm", "arm_swapped")
        if got["arm_name"] != box.arm:
            raise ExerciseFailed(f"arm_name is 'left' or 'right' (box.arm), got {got['arm_name']!r}", "arm_name")
        pick, q_pick = _position(got["pick_pose"], "pick_pose")
        drop, q_place = _position(got["place_pose"], "place_pose")
        if np.allclose(pick, place, atol=1e-6) and np.allclose(drop, centroid, atol=1e-6):
            raise ExerciseFailed("the poses are swapped: pick_pose is where the object is (the cluster's "
                                 "centroid), place_pose where it goes (over the box)", "poses_swapped")
        if not np.allclose(pick, centroid, atol=1e-6):
            raise ExerciseFailed(f"pick_pose's position is the cluster's centroid {np.round(centroid, 4).tolist()}, "
                                 f"got {np.round(pick, 4).tolist()}", "pick_position")
        if not np.allclose(drop, place, atol=1e-6):
            raise ExerciseFailed(f"place_pose's position is `place` {np.round(place, 4).tolist()}, got "
                                 f"{np.round(drop, 4).tolist()}", "place_position")
        for q in (q_pick, q_place):
            if np.allclose(q, 0):
                raise ExerciseFailed("an all-zero quaternion is no rotation at all: the identity is "
                                     "x = y = z = 0, w = 1", "zero_quaternion")
            if np.allclose(q, [1, 0, 0, 0]):
                raise ExerciseFailed("ROS quaternions are (x, y, z, w), the scalar last: the identity is "
                                     "x = y = z = 0, w = 1 (you put the 1 in x)", "scalar_first")
            if not np.allclose(q, [0, 0, 0, 1]):
                raise ExerciseFailed(f"the orientation is the identity (x = y = z = 0, w = 1), got {q.tolist()}",
                                     "orientation")
        try:
            yaml.safe_dump({"object_list": [got]})
        except yaml.YAMLError:
            raise ExerciseFailed("yaml.safe_dump cannot write NumPy numbers: convert each coordinate with "
                                 "float(...) (and the scene number with int(...))", "numpy_numbers") from None
        if set(got) != set(KEYS):
            raise ExerciseFailed(f"only the keys {', '.join(KEYS)}: drop {sorted(set(got) - set(KEYS))}",
                                 "extra_keys")
    return passed(fn, "two clusters of world 2, one for each box")
