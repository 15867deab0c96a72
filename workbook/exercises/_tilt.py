"""Notebook 10: how far a settled object leans, from its orientation."""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ..sim import tilt_degrees
from ._core import case_seed, ExerciseFailed, as_array, passed, refuse_reference, solutions_for


def _cases():
    """Quaternions (x, y, z, w): upright at several yaws, leaning, lying, upside down, and random ones."""
    named = [Rotation.from_euler("xyz", e) for e in ([0, 0, 1.2], [0.3, 0, 2.0], [0, -0.5, 0.4], [np.pi / 2, 0, 0.7],
                                                     [np.pi, 0, 0.2], [0.05, 0.04, -2.9])]
    random = Rotation.random(12, random_state=np.random.default_rng(case_seed(10)))
    return [r.as_quat() for r in named] + list(random.as_quat())


def _mistakes(q):
    R = Rotation.from_quat(q).as_matrix()
    w_first = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()
    roll = Rotation.from_quat(q).as_euler("xyz")[0]
    return [
        ("radians", np.arccos(np.clip(R[2, 2], -1, 1)), "return degrees (np.degrees), not radians"),
        ("rotation_angle", np.degrees(2 * np.arccos(min(abs(q[3]), 1.0))),
         "the whole rotation's angle counts the turn about the vertical too: the tilt is the angle between "
         "the object's z axis (the rotation matrix's third column) and the world's z"),
        ("scalar_first", np.degrees(np.arccos(np.clip(w_first[2, 2], -1, 1))),
         "PyBullet's quaternions are (x, y, z, w): the scalar part comes last"),
        ("roll_only", np.degrees(abs(roll)), "an object can lean by a roll, a pitch or both: use its z axis, "
                                             "not one Euler angle"),
        ("cosine", R[2, 2], "R[2, 2] is the cosine of the tilt: take np.arccos of it, in degrees"),
        ("absolute_cosine", np.degrees(np.arccos(min(abs(R[2, 2]), 1.0))),
         "upside down is 180 degrees from upright: do not take the absolute value of the cosine"),
    ]


def grade_tilt_degrees(fn) -> bool:
    """Grade a learner's `fn(quaternion) -> float`: the degrees between the
    z axis of a body turned by `quaternion` (x, y, z, w) and the world's.
    A wrong answer is named by the mistake that explains it on every case
    it gets wrong (two mistakes can agree on one case)."""
    refuse_reference(fn, tilt_degrees, *solutions_for("tilt"))
    wrong = []
    for q in _cases():
        got = as_array(fn(np.array(q)), "one number: the tilt in degrees")
        if got.size != 1:
            raise ExerciseFailed(f"return one number (the tilt in degrees), got an array of shape {got.shape}",
                                 "not_one_number")
        if abs(float(got) - tilt_degrees(q)) > 1e-6:
            wrong.append((q, float(got)))
    if not wrong:
        return passed(fn, "upright at any yaw, leaning, lying, upside down and 12 random orientations")
    for k, (mistake, _, hint) in enumerate(_mistakes(wrong[0][0])):
        if all(abs(got - _mistakes(q)[k][1]) <= 1e-6 for q, got in wrong):
            raise ExerciseFailed(hint, mistake)
    q, got = wrong[0]
    raise ExerciseFailed(f"for the quaternion {np.round(q, 3).tolist()} the tilt is {tilt_degrees(q):.3f} degrees, "
                         f"you gave {got:.3f}", "other")
