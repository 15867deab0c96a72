"""The RGB-D camera: back-projection on known geometry, noise, lighting, export."""
import numpy as np
import pytest
import pybullet as pb

from workbook.sim import NO_NOISE, Camera, Intrinsics, Lighting, NoiseModel, depth_to_points, frame_to_cloud, look_at
from workbook.geometry import NOISE, load_cloud
from workbook.base import WorkbookError


def test_depth_to_points_follows_the_pinhole_model():
    K = np.array([[500.0, 0, 2.0], [0, 400.0, 1.0], [0, 0, 1]])
    depth = np.full((3, 5), np.nan)
    depth[1, 2] = 2.0   # on the optical axis
    depth[2, 4] = 1.0   # two columns right, one row down
    points = depth_to_points(depth, K)
    np.testing.assert_allclose(points, [[0.0, 0.0, 2.0], [2 * 1.0 / 500, 1 * 1.0 / 400, 1.0]])


def test_camera_looking_down_at_a_plane_sees_it_at_that_distance(flat_floor):
    cam = Camera(flat_floor, look_at([0.3, 0.2, 1.5], [0.3, 0.2, 0.0], up=(1, 0, 0)), Intrinsics(320, 240, 1.2),
                 near=0.1, far=5.0)
    frame = cam.render(noise=NO_NOISE)
    assert np.isfinite(frame.depth).all()
    np.testing.assert_allclose(frame.depth, 1.5, atol=2e-4)
    cloud = frame_to_cloud(frame)
    np.testing.assert_allclose(cloud.points[:, 2], 0.0, atol=2e-4)
    # The footprint of the view: the half field of view at 1.5 m.
    half_width = 1.5 * np.tan(1.2 / 2)
    assert np.ptp(cloud.points[:, 0]) == pytest.approx(2 * half_width * 240 / 320, rel=0.02)
    assert np.ptp(cloud.points[:, 1]) == pytest.approx(2 * half_width, rel=0.02)


@pytest.mark.parametrize("up", [(0, 1, 0), (0, 0, 1), (0, 1, 1)])
def test_tilted_plane_lands_flat_so_the_principal_point_is_right(flat_floor, up):
    """Viewed obliquely, depth varies across the image: a principal point off
    by half a pixel would tilt or lift the floor by millimetres."""
    cam = Camera(flat_floor, look_at([0, 0, 2], [2, 0.3, 0], up=up), Intrinsics(160, 120, 1.2), 0.1, 8.0)
    cloud = frame_to_cloud(cam.render(noise=NO_NOISE))
    assert np.abs(cloud.points[:, 2]).max() < 3e-4


def readme_depth_sigma(z: float) -> float:
    """The README's depth noise (metres) at depth `z` m: sigma = 1 mm + 1.9 mm/m^2 (z - 0.4 m)^2."""
    return 0.001 + 0.0019 * (z - 0.4) ** 2


def test_depth_noise_grows_with_distance_as_the_readme_says(flat_floor):
    """The measured spread of depth on a flat floor at 1 m and 3 m is the README's sigma (within 10%:
    a standard deviation over the 30 000 pixels of a 200 x 150 frame), not only the code's own model."""
    noise = NoiseModel(speckle=0.0, colour_sigma=0.0)   # the default depth noise alone
    measured = {}
    for distance in (1.0, 3.0):
        cam = Camera(flat_floor, look_at([0, 0, distance], [0, 0, 0], up=(1, 0, 0)), Intrinsics(200, 150, 0.5),
                     0.1, 5.0)
        depth = cam.render(noise=noise, seed=1).depth
        measured[distance] = np.nanstd(depth - distance)
        assert measured[distance] == pytest.approx(readme_depth_sigma(distance), rel=0.1)
    assert measured[3.0] > 3 * measured[1.0]


def test_world3_object_points_lie_on_their_objects(world3):
    """Each object's labelled points fall inside its PyBullet bounding box:
    this catches flipped or swapped image axes and a wrong camera pose."""
    import pybullet as pb
    scene, frame, cloud = world3
    for name in scene.labels:
        pts = cloud.of_object(name).points
        lo, hi = (np.array(v) for v in pb.getAABB(scene.bodies[name], physicsClientId=scene.client))
        inside = np.all((pts > lo - 0.02) & (pts < hi + 0.02), axis=1)
        assert inside.mean() > 0.99, name


def test_world3_shows_eight_separate_object_groups_above_the_table(world3):
    from scipy.spatial import cKDTree
    scene, frame, cloud = world3
    counts = cloud.label_counts()
    assert sorted(counts) == sorted(scene.labels) and len(counts) == 8
    assert min(counts.values()) >= 100, counts  # even the glue behind the book shows
    table_top = scene.world.tables["main"].height
    for name in scene.labels:
        assert np.median(cloud.of_object(name).points[:, 2]) > table_top + 0.01
    # Separate: between any two objects there is a gap of at least 1 cm.
    trees = {n: cKDTree(cloud.of_object(n).points) for n in scene.labels}
    for i, a in enumerate(scene.labels):
        for b in scene.labels[i + 1:]:
            gap = trees[b].query(cloud.of_object(a).points)[0].min()
            assert gap > 0.01, (a, b, gap)


def test_world3_noise_gives_the_outlier_filter_real_work(world3):
    from scipy.spatial import cKDTree
    scene, frame, cloud = world3
    speckle = cloud.labels == NOISE
    assert 0.005 < speckle.mean() < 0.03
    # Most speckles float: far from every real surface point.
    clean = cKDTree(cloud.points[~speckle])
    gaps = clean.query(cloud.points[speckle])[0]
    assert np.mean(gaps > 0.01) > 0.5


def test_same_seed_same_frame_other_seed_other_noise(world3):
    scene, frame, cloud = world3
    cam = Camera.from_scene(scene)
    again = cam.render(seed=0)
    np.testing.assert_array_equal(np.nan_to_num(again.depth, nan=-1), np.nan_to_num(frame.depth, nan=-1))
    np.testing.assert_array_equal(again.rgb, frame.rgb)
    other = cam.render(seed=1)
    assert not np.array_equal(np.nan_to_num(other.depth, nan=-1), np.nan_to_num(frame.depth, nan=-1))


def test_lighting_changes_colours_not_geometry(world3):
    scene, _, _ = world3
    cam = Camera.from_scene(scene)
    a = cam.render(noise=NO_NOISE)
    b = cam.render(noise=NO_NOISE, lighting=Lighting.random(3))
    np.testing.assert_array_equal(np.nan_to_num(a.depth), np.nan_to_num(b.depth))
    assert np.abs(a.rgb.astype(int) - b.rgb.astype(int)).mean() > 5
    assert Lighting.random(3) == Lighting.random(3)


def test_intrinsics_are_configurable(world3):
    scene, _, _ = world3
    frame = Camera.from_scene(scene, intrinsics=Intrinsics(320, 240, 1.0)).render()
    assert frame.rgb.shape == (240, 320, 3) and frame.depth.shape == (240, 320)
    assert frame.intrinsics.fx == pytest.approx(160 / np.tan(0.5))
    with pytest.raises(WorkbookError, match="hfov"):
        Intrinsics(640, 480, -1.0)


def test_depth_is_cut_to_the_sensor_range(world3):
    scene, frame, cloud = world3
    d = frame.depth[np.isfinite(frame.depth)]
    assert d.min() >= scene.world.camera.near and d.max() <= scene.world.camera.far


@pytest.mark.parametrize("suffix", [".pcd", ".ply"])
def test_cloud_exports_and_reads_back(world3, tmp_path, suffix):
    _, _, cloud = world3
    sub = cloud.select(slice(0, 5000))
    path = sub.save(tmp_path / f"cloud{suffix}")
    back = load_cloud(path)
    np.testing.assert_allclose(back.points, sub.points, atol=1e-5)
    np.testing.assert_allclose(back.colors, sub.colors, atol=1 / 255)
    assert [p.name for p in tmp_path.iterdir()] == [f"cloud{suffix}"]  # no temporary file left


def test_cloud_export_refuses_unknown_format(world3, tmp_path):
    _, _, cloud = world3
    with pytest.raises(WorkbookError, match=r"cloud\.xyz.*\.pcd or \.ply"):
        cloud.save(tmp_path / "cloud.xyz")
    assert list(tmp_path.iterdir()) == []


def test_camera_sits_on_the_torso_pitched_down_as_in_the_original(world3):
    scene, frame, _ = world3
    T = frame.world_from_camera
    # torso link at base_link (0.051) + (-0.05, 0, 0.939), lowered by the torso joint at its lower
    # limit 0.01 (its axis is -z); the camera 0.065 forward, 0.4 up from it
    np.testing.assert_allclose(T[:3, 3], [-0.05 + 0.065, 0.0, 0.051 + 0.939 - 0.01 + 0.4], atol=1e-9)
    forward = T[:3, 2]
    assert np.arcsin(-forward[2]) == pytest.approx(0.75)  # pitched 0.75 rad down
    assert forward[1] == pytest.approx(0.0)  # looking straight ahead, at the main table
    np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-12)
    assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)  # a rotation, not a reflection


def test_the_camera_pose_is_the_camera_link_of_the_robot_in_the_scene(world3):
    scene, frame, _ = world3
    position, quaternion = scene.robot.link_pose(scene.robot.links["camera_link"])
    R = np.array(pb.getMatrixFromQuaternion(quaternion)).reshape(3, 3)
    np.testing.assert_allclose(frame.world_from_camera[:3, 3], position, atol=1e-6)
    np.testing.assert_allclose(frame.world_from_camera[:3, 2], R[:, 0], atol=1e-6)  # optical axis = link x


def test_turning_the_base_turns_the_camera_about_z(world3):
    scene, frame, _ = world3
    left = Camera.from_scene(scene, base_yaw=np.pi / 2).world_from_camera
    assert left[:3, 2][1] > 0.7  # now looking to the robot's left
    assert left[2, 3] == pytest.approx(frame.world_from_camera[2, 3])


def test_cloud_to_open3d_keeps_points_and_colours(world3):
    _, _, cloud = world3
    pcd = cloud.to_open3d()
    np.testing.assert_array_equal(np.asarray(pcd.points), cloud.points)
    np.testing.assert_array_equal(np.asarray(pcd.colors), cloud.colors)


def test_a_window_renders_exactly_the_pixels_of_the_full_image(world3):
    scene, _, _ = world3
    cam = Camera.from_scene(scene)
    full = cam.render(noise=NO_NOISE)
    u0, v0, w, h = cam.window_around(scene.object_positions()["soap"] + [[0, 0, 0], [0, 0, 0.1]], margin=0.5)
    part = cam.render(noise=NO_NOISE, window=(u0, v0, w, h))
    assert part.rgb.shape == (h, w, 3) and w < 200 and h < 200
    np.testing.assert_array_equal(part.rgb, full.rgb[v0:v0 + h, u0:u0 + w])
    np.testing.assert_allclose(np.nan_to_num(part.depth), np.nan_to_num(full.depth[v0:v0 + h, u0:u0 + w]), atol=1e-4)
    # and its cloud is the same part of the full cloud, with pixels indexed in the full image
    whole, piece = frame_to_cloud(full), frame_to_cloud(part)
    index = {p: i for i, p in enumerate(whole.pixels)}
    rows = np.array([index[p] for p in piece.pixels])
    np.testing.assert_allclose(piece.points, whole.points[rows], atol=1e-4)


def test_a_window_outside_the_image_is_refused(world3):
    scene, _, _ = world3
    with pytest.raises(WorkbookError, match="window"):
        Camera.from_scene(scene).render(window=(600, 0, 100, 100))
