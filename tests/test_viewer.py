"""meshcat helpers, and a real browser showing a cloud."""
import base64
import os
import re
import shutil
import time

import numpy as np
import pybullet as pb
import pytest
from conftest import headless_chromium

from workbook.base import WorkbookError
from workbook.view import (cluster_colour, CAMERA_FOV_DEG, framing, scene_paths, show_cloud, show_clusters,
    show_labels, show_points, show_scene, start_viewer, Recorder, robot_link_transforms, robot_visuals, show_grasp,
    show_object_box, show_robot, show_voxels, update_robot, voxel_mesh)

MAGENTA, CYAN = (1.0, 0.0, 1.0), (0.0, 1.0, 1.0)


@pytest.fixture(scope="module")
def vis():
    return start_viewer()


def test_helpers_put_their_objects_in_the_scene_tree(vis, world3):
    scene, frame, cloud = world3
    show_scene(vis, scene)
    show_cloud(vis, cloud.select(slice(0, 2000)), path="demo/cloud")
    show_clusters(vis, [cloud.of_object(n) for n in scene.labels[:3]], path="demo/clusters")
    show_labels(vis, ["soap", "glue"], [[0.6, 0, 0.7], [0.6, 0.1, 0.7]], path="demo/labels")
    paths = scene_paths(vis)
    for path in ("scene/tables/main", "scene/boxes/left/bottom", "scene/objects/glue", "demo/cloud",
                 "demo/clusters/2", "demo/labels/1"):
        assert f"/meshcat/{path}" in paths, path


def test_each_helper_clears_its_path_first(vis):
    show_clusters(vis, [np.zeros((3, 3)) + i for i in range(4)], path="again")
    show_clusters(vis, [np.zeros((3, 3))], path="again")
    paths = scene_paths(vis)
    assert "/meshcat/again/0" in paths and "/meshcat/again/3" not in paths


def test_headless_chromium_shows_the_cloud_in_its_colours(vis, tmp_path):
    from PIL import Image
    browser = headless_chromium()
    try:
        vis.delete()
        g = np.mgrid[-1.5:1.5:200j, -1.5:1.5:200j].reshape(2, -1).T
        points = np.column_stack([g, np.zeros(len(g))])
        colours = np.where(points[:, :1] > 0, MAGENTA, CYAN)
        show_points(vis, points, colours, path="browser/cloud", point_size=0.05)
        browser.get(vis.url())
        found = {}
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            shot = tmp_path / "meshcat.png"
            browser.save_screenshot(str(shot))
            rgb = np.asarray(Image.open(shot).convert("RGB")).astype(int)
            for name, c in (("magenta", MAGENTA), ("cyan", CYAN)):
                found[name] = np.mean(np.abs(rgb - np.array(c) * 255).max(axis=2) < 40)
            if min(found.values()) > 0.005:
                break
            time.sleep(0.5)
        assert min(found.values()) > 0.005, f"cloud colours not on the page: {found}"
    finally:
        browser.quit()


# -- the robot, the recorder, voxels and grasps: the numbers meshcat is sent ---------------------------------

@pytest.fixture(scope="module")
def world1():
    from workbook.sim import build_scene
    scene = build_scene(1)
    yield scene
    scene.close()


def _sent(vis) -> list:
    """Every command the meshcat server holds now, decoded (msgpack)."""
    import umsgpack
    return [umsgpack.unpackb(base64.b64decode(blob)) for blob in
            re.findall(r'data:application/octet-binary;base64,([A-Za-z0-9+/=]+)', vis.static_html())]


def _transforms(commands) -> dict:
    """path -> (4, 4) of the set_transform commands (meshcat sends column-major)."""
    return {c["path"]: np.array(c["matrix"], dtype=float).reshape(4, 4).T
            for c in commands if c.get("type") == "set_transform"}


def _pose(position, quaternion):
    T = np.eye(4)
    T[:3, :3] = np.array(pb.getMatrixFromQuaternion(list(quaternion))).reshape(3, 3)
    T[:3, 3] = position
    return T


def _corners(v, T):
    """(8, 3) world corners of the bounding box of a visual (box or z cylinder) at world transform T."""
    if v["kind"] == "box":
        half = np.array(v["size"]) / 2
    else:
        length, radius = v["size"]
        half = np.array([radius, radius, length / 2])
    unit = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    return (unit * half) @ T[:3, :3].T + T[:3, 3]


def test_robot_visuals_sit_where_pybullet_puts_the_links_collision_shapes(world1):
    """The URDF gives every link the same boxes and cylinders for its visuals
    and its collisions, so link frame x visual frame must reproduce
    PyBullet's own bounding box of each link. The centre-of-mass frame
    instead of the link frame must not (the arm links' masses sit 16-20 cm
    from their frames), or this test could not tell them apart."""
    robot = world1.robot
    frames = robot_link_transforms(robot)
    by_link = {}
    for v in robot_visuals(robot):
        by_link.setdefault(v["link"], []).append(v)
    checked = 0
    for link, visuals in by_link.items():
        index = robot.links[link]
        if not pb.getCollisionShapeData(robot.body, index, physicsClientId=robot.client):
            continue   # e.g. the camera: drawn, not collided
        lo, hi = pb.getAABB(robot.body, index, physicsClientId=robot.client)
        pts = np.vstack([_corners(v, frames[link] @ v["local"]) for v in visuals])
        # boxes match exactly; PyBullet pads its cylinders' boxes by a few millimetres
        np.testing.assert_allclose(pts.min(axis=0), lo, atol=0.006, err_msg=link)
        np.testing.assert_allclose(pts.max(axis=0), hi, atol=0.006, err_msg=link)
        checked += 1
    assert checked >= 24
    link = "left_upper_arm_roll_link"
    state = pb.getLinkState(robot.body, robot.links[link], computeForwardKinematics=True,
                            physicsClientId=robot.client)
    at_com = np.vstack([_corners(v, _pose(state[0], state[1]) @ v["local"]) for v in by_link[link]])
    lo, _ = pb.getAABB(robot.body, robot.links[link], physicsClientId=robot.client)
    assert np.abs(at_com.min(axis=0) - lo).max() > 0.1


def test_show_robot_sends_each_link_frame_and_the_gripper_closes_around_the_tool_point(vis, world1):
    robot = world1.robot
    show_robot(vis, robot, path="pr2")
    sent = _transforms(_sent(vis))
    visuals = robot_visuals(robot)
    assert len(visuals) == 27
    for side in ("left", "right"):
        pads = []
        for link in (f"{side}_gripper_link", f"{side}_left_finger_link", f"{side}_right_finger_link"):
            np.testing.assert_allclose(sent[f"/meshcat/pr2/{link}"], _pose(*robot.link_pose(robot.links[link])),
                                       atol=1e-5, err_msg=link)
            (v,) = [v for v in visuals if v["link"] == link]
            world = sent[f"/meshcat/pr2/{link}"] @ sent[f"/meshcat/pr2/{link}/0"]
            np.testing.assert_allclose(world, _pose(*robot.link_pose(robot.links[link])) @ v["local"], atol=1e-5)
            if "finger" in link:
                pads.append(world[:3, 3])
        tool, quat = robot.tool_pose(side)
        np.testing.assert_allclose((pads[0] + pads[1]) / 2, tool, atol=1e-4)
        closing = _pose(tool, quat)[:3, 1]
        from workbook.world import FINGER_PAD
        assert abs(abs(np.dot(pads[0] - pads[1], closing)) - (robot.gripper_opening(side) + FINGER_PAD[1])) < 1e-4


def test_cylinders_are_turned_from_pybullets_z_to_meshcats_y(vis, world1):
    robot = world1.robot
    show_robot(vis, robot, path="pr2")
    sent = _transforms(_sent(vis))
    (v,) = [v for v in robot_visuals(robot) if v["link"] == "left_shoulder_pan_link"]
    assert v["kind"] == "cylinder"
    local = sent["/meshcat/pr2/left_shoulder_pan_link/0"]
    np.testing.assert_allclose(local[:3, 1], v["local"][:3, 2], atol=1e-9)   # meshcat's y is PyBullet's z


def test_update_robot_follows_the_arm(vis, world1):
    robot = world1.robot
    show_robot(vis, robot, path="pr2")
    q0 = robot.arm_configuration("left")
    try:
        robot.set_arm("left", q0 + 0.3)
        update_robot(vis, robot, path="pr2")
        sent = _transforms(_sent(vis))
        link = robot.links["left_gripper_link"]
        np.testing.assert_allclose(sent["/meshcat/pr2/left_gripper_link"], _pose(*robot.link_pose(link)), atol=1e-5)
    finally:
        robot.set_arm("left", q0)


def test_the_recorder_keeps_one_frame_every_n_steps_for_the_robot_and_the_objects(vis, world1):
    scene, robot = world1, world1.robot
    q0 = robot.arm_configuration("right")
    recorder = Recorder(robot_path="pr2", scene_path="scene").attach(scene, every=5)
    try:
        robot.hold_arm("right", q0 + np.array([0.3, 0, 0, 0, 0, 0, 0]))
        scene.step_n(23)
    finally:
        recorder.detach()
        robot.hold_arm("right", q0)
    assert recorder._hook not in scene.hooks
    assert recorder.frames == 1 + 23 // 5 and recorder.fps == pytest.approx(48.0)
    scene.step_n(10)
    assert recorder.frames == 5, "a detached recorder kept recording"
    anim = recorder.animation()
    paths = {p.lower(): clip for p, clip in anim.clips.items()}
    for name in scene.labels:
        assert f"/meshcat/scene/objects/{name}" in paths
    clip = paths["/meshcat/pr2/right_gripper_link"]
    keys = clip.tracks["position"].frames
    assert keys == [0, 1, 2, 3, 4] and clip.fps == pytest.approx(48.0)
    moved = np.array(clip.tracks["position"].values)
    assert np.linalg.norm(moved[-1] - moved[0]) > 0.01, "the arm's motion is not in the recording"
    # The objects rest on the table: their last recorded poses are where show_scene draws them now.
    show_scene(vis, scene)
    sent = _transforms(_sent(vis))
    for name in scene.labels:
        T = sent[f"/meshcat/scene/objects/{name}"]
        clip = paths[f"/meshcat/scene/objects/{name}"]
        np.testing.assert_allclose(clip.tracks["position"].values[-1], T[:3, 3], atol=1e-4)
        x, y, z, w = clip.tracks["quaternion"].values[-1]
        R = np.array(pb.getMatrixFromQuaternion([x, y, z, w])).reshape(3, 3)
        np.testing.assert_allclose(R, T[:3, :3], atol=1e-4)


def test_the_recorded_last_frame_is_the_robot_now(world1):
    scene, robot = world1, world1.robot
    with Recorder().attach(scene, every=3) as recorder:
        scene.step_n(9)
    assert recorder.frames == 4
    k = recorder.paths.index("robot/left_gripper_link")
    position, quaternion = robot.link_pose(robot.links["left_gripper_link"])
    np.testing.assert_allclose(recorder.positions[-1][k], position, atol=1e-9)
    np.testing.assert_allclose(recorder.quaternions[-1][k], quaternion, atol=1e-9)


def test_the_recorder_s_animation_reaches_the_viewer(vis, world1):
    with Recorder().attach(world1, every=4) as recorder:
        world1.step_n(8)
    recorder.show(vis, play=False)
    (command,) = [c for c in _sent(vis) if c.get("type") == "set_animation"]
    paths = {a["path"] for a in command["animations"]}
    assert "/meshcat/robot/left_gripper_link" in paths
    assert {f"/meshcat/scene/objects/{n}" for n in world1.labels} <= paths
    assert all(len(t["keys"]) == 3 for a in command["animations"] for t in a["clip"]["tracks"])


def test_voxel_mesh_is_twelve_outward_triangles_per_voxel():
    rng = np.random.default_rng(0)
    centres = (np.unique(rng.integers(0, 40, size=(3000, 3)), axis=0) + 0.5) * 0.02
    vertices, faces = voxel_mesh(centres, 0.02)
    m = len(centres)
    assert vertices.shape == (24 * m, 3) and faces.shape == (12 * m, 3) and faces.max() == 24 * m - 1
    tri = vertices[faces].astype(float)                          # (12 M, 3 corners, 3)
    owner = np.repeat(centres, 12, axis=0)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    outward = tri.mean(axis=1) - owner
    assert np.all(np.einsum("ij,ij->i", normal, outward) > 0), "a triangle faces inwards"
    np.testing.assert_allclose(np.abs(vertices.reshape(m, 24, 3) - centres[:, None]), 0.01, atol=1e-6)


def test_show_voxels_sends_one_geometry_for_thousands_of_voxels(vis):
    rng = np.random.default_rng(1)
    table = (np.unique(rng.integers(0, 60, size=(4000, 2)), axis=0) + 0.5) * 0.02
    voxels = {"table": np.column_stack([table, np.full(len(table), 0.61)]),
              "cluster:0": np.array([[0.5, 0.0, 0.65], [0.5, 0.0, 0.67]])}
    m = sum(len(v) for v in voxels.values())
    show_voxels(vis, voxels, 0.02, path="test/map")   # how fast: bench/viewer.py
    objects = [c for c in _sent(vis) if c.get("type") == "set_object" and c["path"].startswith("/meshcat/test/map")]
    assert [c["path"] for c in objects] == ["/meshcat/test/map"]
    (geometry,) = objects[0]["object"]["geometries"]
    attributes = geometry["data"]["attributes"]
    assert len(attributes["position"]["array"].data) == 24 * m * 3 * 4      # float32 x, y, z per vertex
    assert len(geometry["data"]["index"]["array"].data) == 12 * m * 3 * 4   # uint32 corners per triangle
    colours = np.frombuffer(attributes["color"]["array"].data, dtype=np.float32).reshape(-1, 3)
    np.testing.assert_allclose(colours[-1], cluster_colour(0), atol=1e-6)


def test_show_grasp_puts_the_pads_either_side_of_the_grasp_point(vis):
    from workbook.manipulation import Grasp, ObjectBox
    from workbook.world import FINGER_PAD
    R = np.column_stack([[0, 0, -1.0], [0, 1.0, 0], [1.0, 0, 0]])          # approach down, close along y
    grasp = Grasp("top", np.array([0.5, 0.1, 0.7]), R, 0.06)
    show_grasp(vis, grasp, path="test/grasp")
    box = ObjectBox(np.array([0.5, 0.1, 0.68]), np.array([[0.0, 1.0], [-1.0, 0.0]]), np.array([0.1, 0.06, 0.08]),
                    0.72, 0.64)
    show_object_box(vis, box, path="test/box")
    sent = _transforms(_sent(vis))
    left, right = sent["/meshcat/test/grasp/pad_left"][:3, 3], sent["/meshcat/test/grasp/pad_right"][:3, 3]
    np.testing.assert_allclose((left + right) / 2, grasp.position, atol=1e-9)
    np.testing.assert_allclose(left - right, (0.06 + FINGER_PAD[1]) * R[:, 1], atol=1e-9)
    np.testing.assert_allclose(sent["/meshcat/test/grasp/axes"][:3, :3], R, atol=1e-9)
    T = sent["/meshcat/test/box"]
    np.testing.assert_allclose(T[:3, 3], box.centre, atol=1e-9)
    np.testing.assert_allclose(T[:3, 0], [0, 1, 0], atol=1e-9)


def _in_view(points, target, eye, aspect):
    """Which (N, 3) points a camera at `eye` looking at `target` sees, with meshcat's field of view."""
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, [0, 0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    rel = points - eye
    depth = rel @ forward
    tan_v = np.tan(np.radians(CAMERA_FOV_DEG) / 2)
    return (depth > 0) & (np.abs(rel @ up) <= depth * tan_v) & (np.abs(rel @ right) <= depth * aspect * tan_v)


@pytest.mark.parametrize("direction", [(-0.75, 0.0, 0.66), (1.0, -1.0, 0.8), (0.0, 0.3, 1.0)])
def test_framing_keeps_the_points_in_view_and_comes_as_near_as_it_can(direction):
    """frame_view's camera sees (nearly) all the points, looks along -direction,
    and is near: from 15% nearer, more of them fall outside the view."""
    rng = np.random.default_rng(3)
    points = rng.uniform([0.3, -0.45, 0.62], [0.9, 0.45, 0.85], (4000, 3))
    points = np.vstack([points, [[5.0, 5.0, 5.0]]])           # a far speck must not pull the camera back
    target, eye = framing(points, direction, margin=1.0, aspect=2.0)
    back = (eye - target) / np.linalg.norm(eye - target)
    assert np.allclose(back, np.asarray(direction) / np.linalg.norm(direction))
    assert np.mean(_in_view(points, target, eye, 2.0)) >= 0.97
    nearer = target + 0.85 * (eye - target)
    assert np.mean(_in_view(points, target, nearer, 2.0)) < 0.97
    assert np.linalg.norm(eye - target) < 1.5               # the speck at 5 m is ignored


def test_each_start_viewer_is_a_new_viewer_with_its_own_server(vis):
    other = start_viewer()
    try:
        assert other is not vis and other.window.server_proc.pid != vis.window.server_proc.pid
        show_points(other, np.zeros((3, 3)), path="only/here")
        assert "/meshcat/only/here" in scene_paths(other) and "/meshcat/only/here" not in scene_paths(vis)
    finally:
        other.window.server_proc.kill()


def test_bad_arguments_to_the_viewer_are_a_workbook_error():
    with pytest.raises(WorkbookError, match="points: framing needs at least one finite point"):
        framing(np.full((4, 3), np.nan))
    with pytest.raises(WorkbookError, match="every: expected at least 1 physics step"):
        Recorder().attach(None, every=0)
