"""A picture of the whole scene for a run's report: the tables and boxes seen from above, in front of the robot."""
from __future__ import annotations

import numpy as np

from ..sim import NO_NOISE, Camera, Intrinsics, look_at


def snapshot(scene, width: int = 800, height: int = 600) -> np.ndarray:
    """(H, W, 3) uint8: the whole scene seen from above, in front of the robot and to its right."""
    yaw = scene.robot.base_yaw() if scene.robot is not None else 0.0
    c, s = np.cos(yaw), np.sin(yaw)
    eye = np.array([2.0 * c + 0.9 * s, 2.0 * s - 0.9 * c, 2.0])     # in front of the robot, to its right
    camera = Camera(scene.client, look_at(eye, [0.2 * c, 0.2 * s, 0.55]), Intrinsics(width, height, 1.1),
                    near=0.1, far=8.0)
    return camera.render(noise=NO_NOISE, seed=0).rgb
