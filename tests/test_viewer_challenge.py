"""The challenge notebook's helpers: camera outlines and pass-through boxes in
meshcat, the unknown-object test's plot and the normal histograms' plot."""
import base64
import re

import numpy as np
import pytest

from workbook.sim import Intrinsics, camera_pose
from workbook.recognition import object_tables, table_params
from workbook.view import camera_frustum, show_camera, show_pass_through, start_viewer
from workbook.world import load_world


@pytest.fixture(scope="module")
def vis():
    return start_viewer()


@pytest.fixture(scope="module")
def challenge():
    return load_world("challenge")


def _sent(vis) -> list:
    """Every command the meshcat server holds now, decoded (msgpack)."""
    import umsgpack
    return [umsgpack.unpackb(base64.b64decode(blob)) for blob in
            re.findall(r'data:application/octet-binary;base64,([A-Za-z0-9+/=]+)', vis.static_html())]


def _object(vis, path):
    (command,) = [c for c in _sent(vis) if c.get("type") == "set_object" and c["path"] == f"/meshcat/{path}"]
    return command["object"]


def _transform(vis, path):
    (command,) = [c for c in _sent(vis) if c.get("type") == "set_transform" and c["path"] == f"/meshcat/{path}"]
    return np.array(command["matrix"], dtype=float).reshape(4, 4).T   # meshcat sends column-major


def test_the_frustum_runs_from_the_optical_centre_to_a_rectangle_of_the_field_of_view():
    intr = Intrinsics(640, 480, 1.5)
    R = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])   # looking along +x, image x to -y
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, [0.1, 0.2, 1.3]
    seg = camera_frustum(T, intr, depth=0.5)
    assert seg.shape == (16, 3)
    apex, corners = seg[0::4], seg[1::4]
    np.testing.assert_allclose(apex, np.tile(T[:3, 3], (4, 1)))
    np.testing.assert_allclose(corners[:, 0], 0.1 + 0.5)                 # all 0.5 m along the optical axis
    width, height = np.ptp(corners[:, 1]), np.ptp(corners[:, 2])
    assert width / height == pytest.approx(640 / 480)
    assert 2 * np.arctan(width / 2 / 0.5) == pytest.approx(1.5)          # the horizontal field of view
    np.testing.assert_allclose(seg[2::4], corners)                       # the rectangle's edges start at the corners
    np.testing.assert_allclose(seg[3::4], np.roll(corners, -1, axis=0))


def test_turned_left_the_camera_looks_at_the_left_table(challenge):
    """The camera pose follows the base joint: at +pi/2 its optical axis
    meets the left table's top inside the pass-through box made for it."""
    T = camera_pose(challenge.camera, challenge.robot, base_yaw=np.pi / 2)
    table = object_tables(challenge)["left"]
    p = table_params(table)
    origin, forward = T[:3, 3], T[:3, 2]
    hit = origin + forward * (table.height - origin[2]) / forward[2]
    assert p.pass_x[0] < hit[0] < p.pass_x[1] and p.pass_y[0] < hit[1] < p.pass_y[1]
    assert table.contains_xy(hit[:2])


def test_show_camera_sends_the_frustum_as_line_segments(vis, challenge):
    intr = Intrinsics(challenge.camera.width, challenge.camera.height, challenge.camera.hfov)
    T = camera_pose(challenge.camera, challenge.robot, base_yaw=-np.pi / 2)
    show_camera(vis, T, intr, path="test/camera", depth=0.4, colour=(1.0, 0.0, 0.0))
    obj = _object(vis, "test/camera")
    assert obj["object"]["type"] == "LineSegments"
    (geometry,) = obj["geometries"]
    attributes = geometry["data"]["attributes"]
    position = np.frombuffer(attributes["position"]["array"].data, dtype=np.float32).reshape(-1, 3)
    np.testing.assert_allclose(position, camera_frustum(T, intr, 0.4), atol=1e-6)
    colour = np.frombuffer(attributes["color"]["array"].data, dtype=np.float32).reshape(-1, 3)
    np.testing.assert_allclose(colour, np.tile([1.0, 0.0, 0.0], (16, 1)))


def test_show_pass_through_draws_the_box_perception_keeps(vis, challenge):
    table = object_tables(challenge)["right"]
    p = table_params(table)
    show_pass_through(vis, p, path="test/pass")
    T = _transform(vis, "test/pass")
    np.testing.assert_allclose(T[:3, 3], [np.mean(p.pass_x), np.mean(p.pass_y), np.mean(p.pass_z)], atol=1e-9)
    np.testing.assert_allclose(T[:3, :3], np.eye(3), atol=1e-12)
    geometry = _object(vis, "test/pass")["geometries"][0]
    assert (geometry["width"], geometry["height"], geometry["depth"]) == pytest.approx(
        (np.ptp(p.pass_x), np.ptp(p.pass_y), np.ptp(p.pass_z)))
    assert table.size[0] == pytest.approx(np.ptp(p.pass_x))   # the table's footprint: it is not turned


def test_plot_novelty_draws_each_distance_against_the_threshold():
    import matplotlib.pyplot as plt
    from matplotlib.colors import to_rgba

    from workbook.view import plot_novelty
    names = ["soap", "duck", "mug"]
    distance, confidence = [0.8, 4.4, 2.7], [0.67, 0.86, 0.64]
    fig = plot_novelty(names, distance, 1.93, confidence=confidence, known=[True, False, False])
    try:
        left, right = fig.axes
        np.testing.assert_allclose([b.get_width() for b in left.patches[:3]], confidence)
        np.testing.assert_allclose([b.get_width() for b in right.patches[:3]], distance)
        assert [b.get_facecolor() for b in right.patches[:3]] == [to_rgba("tab:blue")] + [to_rgba("tab:orange")] * 2
        (line,) = right.lines
        assert line.get_xdata()[0] == pytest.approx(1.93)
        assert [t.get_text() for t in left.get_yticklabels()] == names
    finally:
        plt.close(fig)
    fig = plot_novelty(names, distance, 1.93)
    try:
        assert len(fig.axes) == 1
    finally:
        plt.close(fig)


def test_plot_normal_histograms_puts_each_component_on_its_value_axis():
    import matplotlib.pyplot as plt

    from workbook.perception import normal_histogram
    from workbook.view import plot_normal_histograms
    facing = np.tile([-1.0, 0.0, 0.0], (50, 1))                      # a face turned to a camera on -x
    histograms = {"front": normal_histogram(facing, 8), "side": normal_histogram(facing[:, [1, 0, 2]], 8),
                  "third": normal_histogram(facing, 8)}
    fig = plot_normal_histograms(histograms, ncols=2)
    try:
        axes = fig.axes
        assert len(axes) == 4 and not axes[3].axison                    # 3 panels in a 2 x 2 grid
        nx, ny, nz = axes[0].lines
        np.testing.assert_allclose(nx.get_xdata(), np.linspace(-0.875, 0.875, 8))
        assert nx.get_ydata()[0] == 1.0 and ny.get_ydata()[4] == 1.0 and nz.get_ydata()[4] == 1.0
        assert axes[1].lines[1].get_ydata()[0] == 1.0                   # the side view: ny at -1
        assert axes[0].get_title() == "front"
    finally:
        plt.close(fig)
