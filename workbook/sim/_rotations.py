"""The rotation error the robot's IK asks for at every step, to the bit of scipy's Rotation, in a third of its time.

scipy's `Rotation` checks and copies its quaternions on every call; the IK
calls it about a hundred thousand times in the main job. The compiled
routines behind it (scipy's private `_rotation_cy`) give the same bits
without those checks, so they are used where this scipy has them with the
signatures used here and they agree with `Rotation` on a test pair as this
module loads; with any other scipy, `Rotation` itself.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

try:   # scipy's private module, which another scipy may move or change
    from scipy.spatial.transform import _rotation_cy as _quat
except ImportError:
    _quat = None


def _plain(target, current) -> np.ndarray:
    return (Rotation.from_quat(target[0]) * Rotation.from_quat(current[0]).inv()).as_rotvec()


def _compiled(target, current) -> np.ndarray:
    t = _quat.from_quat(target, normalize=True, copy=True, scalar_first=False)
    c = _quat.inv(_quat.from_quat(current, normalize=True, copy=True, scalar_first=False))
    turn = _quat.from_quat(_quat.compose_quat(t, c), normalize=True, copy=False, scalar_first=False)
    return np.asarray(_quat.as_rotvec(turn, degrees=False)[0])


def _chosen():
    """`_compiled` where it runs and gives `_plain`'s bits on a test pair, else `_plain`."""
    if _quat is None:
        return _plain
    pair = np.array([[0.1, -0.7, 0.3, 0.6]]), np.array([[0.2, 0.5, -0.1, 0.8]])
    try:
        same = _compiled(*pair).tobytes() == _plain(*pair).tobytes()
    except Exception:   # noqa: BLE001 - any change in the private routines' signatures means the plain way
        same = False
    return _compiled if same else _plain


_ROUTINE = _chosen()


def rotation_error(target, current) -> np.ndarray:
    """(3,) the rotation vector (rad) that turns orientation `current` into
    `target` (each a quaternion x, y, z, w, (1, 4) float64, normalised or
    not): `(Rotation.from_quat(target) * Rotation.from_quat(current).inv())
    .as_rotvec()`, to the bit."""
    return _ROUTINE(target, current)
