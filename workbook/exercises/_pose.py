"""Notebook 12: an SDF pose (x y z roll pitch yaw) as a 4x4 transform."""
from __future__ import annotations

import numpy as np

from ..geometry import make_transform, rpy_matrix
from ._core import ExerciseFailed, as_array, case_seed, passed, refuse_reference, solutions_for


def sdf_transform(pose) -> np.ndarray:
    """The package's answer: (4, 4) from SDF's x y z roll pitch yaw (metres, radians, fixed axes x, y, z)."""
    x, y, z, roll, pitch, yaw = (float(v) for v in pose)
    return make_transform(rpy_matrix(roll, pitch, yaw), [x, y, z])


def _cases() -> list:
    """Poses: none, a translation, a yaw alone, a roll alone, roll and pitch together, a table's, and random ones."""
    named = [(0, 0, 0, 0, 0, 0), (0.5, -0.2, 0.8, 0, 0, 0), (0, 0, 0, 0, 0, 1.2), (0, 0, 0, 0.7, 0, 0),
             (0.1, 0.2, 0.3, 0.4, -0.6, 2.0), (1.2, 0.0, 0.0, 0.0, 0.0, 1.5708)]
    rng = np.random.default_rng(case_seed(12))
    random = np.column_stack([rng.uniform(-1, 1, (10, 3)), rng.uniform(-np.pi, np.pi, (10, 3))])
    return [np.array(p, float) for p in named] + list(random)


def _mistakes(pose) -> list:
    """(mistake, the transform it gives, its hint) for one pose."""
    x, y, z, r, p, w = pose
    right = sdf_transform(pose)
    moved_row = np.eye(4)
    moved_row[:3, :3], moved_row[3, :3] = right[:3, :3], (x, y, z)
    return [
        ("rotation_order", make_transform(rpy_matrix(r, 0, 0) @ rpy_matrix(0, p, 0) @ rpy_matrix(0, 0, w), [x, y, z]),
         "SDF turns about the fixed axes, roll about x first, then pitch about y, then yaw about z: "
         "R = Rz(yaw) @ Ry(pitch) @ Rx(roll), the last turn on the left"),
        ("transposed", make_transform(right[:3, :3].T, [x, y, z]),
         "the rotation's columns are the model's own axes in its parent's frame: you have its transpose, the inverse"),
        ("degrees", sdf_transform((x, y, z, *np.radians([r, p, w]))),
         "SDF's angles are radians (only SDF 1.9's degrees=\"true\" makes them degrees): do not convert them"),
        ("translation_in_bottom_row", moved_row,
         "the translation goes in the last column (T[:3, 3]); the bottom row stays 0 0 0 1"),
        ("no_translation", make_transform(right[:3, :3]), "the pose's x y z is the translation: put it in T[:3, 3]"),
        ("negated_angles", sdf_transform((x, y, z, -r, -p, -w)),
         "a positive angle turns counter-clockwise about its axis (the right-hand rule): check the signs of the sines"),
    ]


def grade_sdf_pose(fn) -> bool:
    """Grade a learner's `fn(pose) -> (4, 4)`: the homogeneous transform of an
    SDF pose (x, y, z, roll, pitch, yaw). A wrong answer is named by the
    mistake that explains it on every case it gets wrong."""
    refuse_reference(fn, sdf_transform, *solutions_for("sdf_pose"))
    wrong = []
    for pose in _cases():
        got = as_array(fn(pose.copy()), "a (4, 4) array: the pose's transform")
        if got.shape != (4, 4):
            raise ExerciseFailed(f"return a (4, 4) array, got one of shape {got.shape}", "not_4x4")
        if not np.allclose(got, sdf_transform(pose), atol=1e-6):
            wrong.append((pose, got))
    if not wrong:
        return passed(fn, "no pose, a translation, a yaw, a roll, all six at once and 10 random poses")
    for k, (mistake, _, hint) in enumerate(_mistakes(wrong[0][0])):
        if all(np.allclose(got, _mistakes(pose)[k][1], atol=1e-6) for pose, got in wrong):
            raise ExerciseFailed(hint, mistake)
    pose, got = wrong[0]
    raise ExerciseFailed(f"for the pose {np.round(pose, 3).tolist()} the transform is "
                         f"{np.round(sdf_transform(pose), 3).tolist()}, you gave {np.round(got, 3).tolist()}", "other")
