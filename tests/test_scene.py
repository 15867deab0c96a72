"""Building worlds in PyBullet: counts, settled poses, mesh objects."""
import textwrap

import numpy as np
import pybullet as pb
import pytest

from workbook.sim import NO_NOISE, Camera, frame_to_cloud, build_scene
from workbook.world import load_world


@pytest.mark.parametrize("world, count", [(1, 3), (2, 5), (3, 8)])
def test_world_builds_its_objects_and_they_settle_where_the_yaml_says(world, count):
    with build_scene(world) as scene:
        assert len(scene.bodies) == count
        scene.step(1.0)  # a further second: still at rest
        for placement in load_world(world).objects:
            position, _ = scene.object_pose(placement.name)
            assert np.linalg.norm(position - placement.position) < 0.01, placement.name
            velocity = np.linalg.norm(pb.getBaseVelocity(scene.bodies[placement.name],
                                                          physicsClientId=scene.client)[0])
            assert velocity < 1e-2, placement.name


def test_challenge_world_has_catalogue_objects_and_distractors():
    with build_scene("challenge") as scene:
        world = scene.world
        assert len(world.names()) == 8
        distractors = [p.name for p in world.objects if p.distractor]
        assert len(distractors) >= 2 and set(distractors) <= set(scene.bodies)
        for p in world.objects:
            assert np.linalg.norm(scene.object_pose(p.name)[0] - p.position) < 0.01, p.name


def test_the_furniture_is_there():
    with build_scene(1) as scene:
        assert {"floor", "robot", "table:main", "table:side_left", "table:side_right", "box:left",
                "box:right"} <= set(scene.static)
        # The red box is open: a point inside it, below the rim, is free space.
        hits = pb.rayTest([0, 0.71, 1.0], [0, 0.71, 0.0], physicsClientId=scene.client)[0]
        assert hits[0] == scene.static["box:left"]
        assert hits[3][2] == pytest.approx(0.605 - 0.3 + 0.01, abs=2e-3)  # the box's floor (rim 0.605, 0.3 deep), not a lid


def test_a_mesh_object_behaves_like_a_primitive(tmp_path):
    """The duck from pybullet_data and a box of about its size, side by side:
    both settle where placed, rest on the table and are seen by the camera."""
    cat = tmp_path / "cat.yaml"
    cat.write_text(textwrap.dedent("""\
        objects:
          duck:
            shape: mesh
            mesh: pybullet_data/duck.obj
            texture_image: pybullet_data/duckCM.png
            scale: 0.05
            rpy: [1.5708, 0, 0]
            mass: 0.1
          crate:
            shape: box
            size: [0.08, 0.05, 0.077]
            mass: 0.1
            texture: {palette: ["#3366cc", "#ffffff"], pattern: stripes, seed: 3}
        """))
    world = tmp_path / "w.yaml"
    world.write_text(textwrap.dedent("""\
        name: ducks
        test_scene_num: 9
        objects:
          - {name: duck, pose: [0.6, 0.1, 0.61, 0.5]}
          - {name: crate, pose: [0.6, -0.1, 0.61, 0.5]}
        """))
    with build_scene(world, cat) as scene:
        cloud = frame_to_cloud(Camera.from_scene(scene).render(noise=NO_NOISE))
        for name, y in (("duck", 0.1), ("crate", -0.1)):
            spec = scene.specs[name]
            assert np.linalg.norm(scene.object_pose(name)[0] - [0.6, y, 0.61]) < 0.01, name
            lo, hi = pb.getAABB(scene.bodies[name], physicsClientId=scene.client)
            assert lo[2] == pytest.approx(0.61, abs=0.01), name  # resting on the table top
            assert hi[2] - lo[2] == pytest.approx(spec.height, abs=0.015), name
            points = cloud.of_object(name).points
            assert len(points) > 300, name
            assert np.median(points[:, 2]) > 0.62, name
        assert scene.specs["duck"].shape == "mesh"
