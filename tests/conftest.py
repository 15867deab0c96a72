import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def world3():
    """World 3 built once, its torso-camera frame (noise seed 0) and cloud."""
    from workbook.camera import frame_to_cloud
    from workbook.scene import build_scene
    scene = build_scene(3)
    frame = scene.camera().render(seed=0)
    cloud = frame_to_cloud(frame)
    yield scene, frame, cloud
    scene.close()


@pytest.fixture
def flat_floor():
    """A PyBullet client holding only a large flat floor with its top at z = 0."""
    import pybullet as pb
    client = pb.connect(pb.DIRECT)
    col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[20, 20, 0.01], physicsClientId=client)
    vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=[20, 20, 0.01], rgbaColor=[0.5, 0.5, 0.5, 1],
                               physicsClientId=client)
    pb.createMultiBody(0, col, vis, basePosition=[0, 0, -0.01], physicsClientId=client)
    yield client
    pb.disconnect(client)
