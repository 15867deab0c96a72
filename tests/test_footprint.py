"""Issue 19: an object's footprint comes from its own shape, whatever its yaw."""
import numpy as np
import pytest
import trimesh

from model_folders import scan_mesh
from workbook.geometry import footprint, rpy_matrix


@pytest.mark.parametrize("yaw", [0.0, 0.4, np.pi / 4, 2.2, -1.05])
def test_a_yawed_box_mesh_keeps_its_own_width_and_length(yaw):
    vertices = trimesh.creation.box(extents=(0.06, 0.19, 0.15)).vertices
    fp = footprint(vertices, rpy_matrix(0.0, 0.0, yaw))
    assert fp.width == pytest.approx(0.06, abs=1e-9) and fp.length == pytest.approx(0.19, abs=1e-9)
    assert fp.height == pytest.approx(0.15, abs=1e-9)
    own_short_axis = rpy_matrix(0.0, 0.0, yaw)[:, 0]     # the box's x axis, turned
    assert abs(fp.width_axis @ own_short_axis) == pytest.approx(1.0, abs=1e-9)
    aabb_width = np.ptp((vertices @ rpy_matrix(0, 0, yaw).T)[:, 0])
    if abs(np.sin(2 * yaw)) > 0.5:
        assert aabb_width > 0.1   # what an axis-aligned box would have said


def test_the_scan_with_an_uneven_underside_and_noise_measures_its_own_size_at_any_yaw():
    vertices = scan_mesh().vertices
    widths = [footprint(vertices, rpy_matrix(0, 0, yaw)).width for yaw in np.linspace(0, np.pi, 7)]
    assert np.ptp(widths) < 1e-9 and 0.049 < widths[0] < 0.052


def test_a_lying_object_measures_its_height_and_footprint_as_it_lies():
    vertices = trimesh.creation.box(extents=(0.06, 0.19, 0.15)).vertices
    fp = footprint(vertices, rpy_matrix(np.pi / 2, 0.0, 0.3), position=(0.5, 0.1, 0.7))
    assert (fp.width, fp.length, fp.height) == pytest.approx((0.06, 0.15, 0.19), abs=1e-9)
    assert fp.centre == pytest.approx((0.5, 0.1, 0.7 - 0.19 / 2), abs=1e-9)


def test_a_yawed_mesh_entry_measures_its_own_width_not_its_axis_aligned_box(tmp_path):
    """What the clutter pick experiment needs: a mesh turned in the world
    keeps the narrow width of its own shape (0.05 m), where the x-extent of
    its axis-aligned box (the old rule) is nearly twice that."""
    from model_folders import BOX_TEXT, catalogue_text, write_obj
    from workbook.world import load_catalogue
    from workbook.sim import shape_vertices
    write_obj(tmp_path)
    (tmp_path / "c.yaml").write_text(catalogue_text("scan.obj", "material_0.png", BOX_TEXT))
    spec = load_catalogue(tmp_path / "c.yaml")["scan"]
    vertices = shape_vertices(spec)
    assert vertices.shape[1] == 3 and vertices[:, 2].min() == pytest.approx(0.0, abs=1e-9)
    for yaw in (0.0, 0.8, 2.0):
        R = rpy_matrix(0.0, 0.0, yaw)
        fp = footprint(vertices, R)
        assert fp.width == pytest.approx(0.0507, abs=1e-3) and fp.length == pytest.approx(0.0712, abs=1e-3)
    assert np.ptp((vertices @ rpy_matrix(0, 0, 0.8).T)[:, 0]) > 1.4 * fp.width


def test_the_pick_experiment_measures_a_yawed_mesh_by_its_own_width(tmp_path):
    """run --clutter's "pickable" asks `true_grasp_axes` how wide an object
    lies; for a mesh turned by any yaw that is its own narrow side (0.05 m),
    not the x-extent of its box in the mesh's frame (0.07 m, the old rule)."""
    import pybullet as pb

    from model_folders import BOX_TEXT, catalogue_text, write_obj
    from workbook.world import load_catalogue
    from workbook.jobs import true_grasp_axes
    write_obj(tmp_path)
    (tmp_path / "c.yaml").write_text(catalogue_text("scan.obj", "material_0.png", BOX_TEXT))
    spec = load_catalogue(tmp_path / "c.yaml")["scan"]
    for yaw in (0.0, 0.8, 2.4):
        width, axis = true_grasp_axes(spec, pb.getQuaternionFromEuler([0.0, 0.0, yaw]))
        assert width == pytest.approx(0.0507, abs=1e-3) and width < spec.size[0] - 0.015
        assert abs(axis @ rpy_matrix(0.0, 0.0, yaw)[:, 1]) == pytest.approx(1.0, abs=1e-3)   # across its y side
