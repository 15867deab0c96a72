"""The catalogue, worlds and pick lists: what loads, and what bad input says."""
import textwrap

import numpy as np
import pytest

from workbook.world import load_catalogue, texture_image, load_boxes, load_pick_list, load_world
from workbook.base import WorkbookError

REFERENCE_SIZES = {  # the reference figures' box extents (glue: see the catalogue's note)
    "biscuits": (0.19, 0.06, 0.15), "book": (0.13, 0.02, 0.206), "eraser": (0.135, 0.06, 0.05),
    "snacks": (0.165, 0.06, 0.235), "soap": (0.14, 0.065, 0.1), "soap2": (0.065, 0.04, 0.105),
    "sticky_notes": (0.043, 0.055, 0.12),
}


def test_builtin_catalogue_has_the_eight_objects_at_reference_sizes():
    cat = load_catalogue()
    assert sorted(cat.names) == sorted(["biscuits", "soap", "soap2", "book", "glue", "sticky_notes",
                                        "snacks", "eraser"])
    for name, size in REFERENCE_SIZES.items():
        assert cat[name].size == pytest.approx(size)
        assert cat[name].mass == pytest.approx(0.1)
    assert cat["glue"].shape == "cylinder" and cat["glue"].height == pytest.approx(0.133)


def test_two_pairs_share_a_palette_so_colour_alone_confuses_them():
    cat = load_catalogue()
    assert cat["soap"].texture.colours == cat["soap2"].texture.colours
    assert cat["biscuits"].texture.colours == cat["snacks"].texture.colours
    others = {cat[n].texture.colours for n in ("book", "glue", "sticky_notes", "eraser", "soap", "biscuits")}
    assert len(others) == 6


def test_textures_are_deterministic_and_differ_by_recipe():
    cat = load_catalogue()
    a = texture_image(cat["soap"].texture)
    np.testing.assert_array_equal(a, texture_image(cat["soap"].texture))
    b = texture_image(cat["soap2"].texture)
    assert a.shape == b.shape == (256, 256, 3)
    assert np.mean(a != b) > 0.1  # same palette, different print


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


GOOD_OBJECT = """\
objects:
  cube:
    shape: box
    size: [0.05, 0.05, 0.05]
    mass: 0.1
    texture: {palette: ["#ff0000", "#00ff00"], pattern: dots, seed: 1}
"""


def one_line_error(excinfo):
    message = str(excinfo.value)
    assert "\n" not in message
    return message


def test_malformed_yaml_names_the_file_and_line(tmp_path):
    path = write(tmp_path, "cat.yaml", "objects:\n  cube: {shape: box, size: [0.1, 0.1\n  other: 1\n")
    with pytest.raises(WorkbookError) as exc:
        load_catalogue(path)
    message = one_line_error(exc)
    assert str(path) in message and "malformed YAML" in message
    assert exc.value.line is not None


def test_negative_size_names_the_file_line_and_field(tmp_path):
    path = write(tmp_path, "cat.yaml", GOOD_OBJECT.replace("[0.05, 0.05, 0.05]", "[0.05, -0.05, 0.05]"))
    with pytest.raises(WorkbookError) as exc:
        load_catalogue(path)
    message = one_line_error(exc)
    assert f"{path}:4: objects.cube.size" in message and "positive" in message


def test_missing_mesh_file_names_the_field(tmp_path):
    path = write(tmp_path, "cat.yaml", """\
        objects:
          statue:
            shape: mesh
            mesh: meshes/statue.obj
            mass: 0.3
        """)
    with pytest.raises(WorkbookError) as exc:
        load_catalogue(path)
    message = one_line_error(exc)
    assert str(path) in message and "objects.statue.mesh" in message and "statue.obj" in message


@pytest.mark.parametrize("change, field", [
    (("shape: box", "shape: cone"), "objects.cube.shape"),
    (("pattern: dots", "pattern: plaid"), "objects.cube.texture.pattern"),
    (("mass: 0.1", "mass: heavy"), "objects.cube.mass"),
    (('"#ff0000"', '"red"'), "objects.cube.texture.palette"),
])
def test_other_bad_fields_are_named(tmp_path, change, field):
    path = write(tmp_path, "cat.yaml", GOOD_OBJECT.replace(*change))
    with pytest.raises(WorkbookError, match=field.replace(".", r"\.")):
        load_catalogue(path)


def test_unknown_object_in_a_world_names_the_world_file_and_line(tmp_path):
    from workbook.sim import build_scene
    cat = write(tmp_path, "cat.yaml", GOOD_OBJECT)
    world = write(tmp_path, "w.yaml", """\
        name: mine
        test_scene_num: 9
        objects:
          - {name: cube, pose: [0.6, 0.0, 0.61, 0.0]}
          - {name: teapot, pose: [0.6, 0.2, 0.61, 0.0]}
        """)
    with pytest.raises(WorkbookError) as exc:
        build_scene(world, cat)
    message = one_line_error(exc)
    assert f"{world}:5" in message and "'teapot'" in message and "cube" in message


def test_a_users_own_catalogue_and_world_build(tmp_path):
    from workbook.sim import build_scene
    cat = write(tmp_path, "cat.yaml", GOOD_OBJECT)
    world = write(tmp_path, "w.yaml", """\
        name: mine
        test_scene_num: 9
        objects:
          - {name: cube, pose: [0.6, 0.0, 0.61, 0.3]}
        """)
    with build_scene(world, cat) as scene:
        assert scene.labels == ["cube"]
        assert np.linalg.norm(scene.object_pose("cube")[0] - [0.6, 0.0, 0.61]) < 0.01


def test_pick_lists_follow_the_reference_order_and_groups():
    cat = load_catalogue()
    p3 = load_pick_list(3, cat)
    assert [i.name for i in p3.items] == ["sticky_notes", "book", "snacks", "biscuits", "eraser", "soap2",
                                          "soap", "glue"]
    assert [i.group for i in load_pick_list(1, cat).items] == ["green", "green", "red"]
    assert len(load_pick_list(2, cat).items) == 5


def test_pick_list_with_unknown_object_names_file_and_line(tmp_path):
    path = write(tmp_path, "p.yaml", """\
        test_scene_num: 1
        object_list:
          - {name: soap, group: red}
          - {name: teapot, group: green}
        """)
    with pytest.raises(WorkbookError) as exc:
        load_pick_list(path, load_catalogue())
    assert f"{path}:4" in one_line_error(exc)


def test_boxes_red_left_green_right():
    boxes = {b.group: b for b in load_boxes()}
    assert boxes["red"].arm == "left" and boxes["red"].position[1] > 0
    assert boxes["green"].arm == "right" and boxes["green"].position[1] < 0
    assert boxes["red"].position == pytest.approx((0, 0.71, 0.605))


def test_worlds_hold_the_reference_poses():
    assert [len(load_world(n).objects) for n in (1, 2, 3)] == [3, 5, 8]
    w3 = {p.name: p for p in load_world(3).objects}
    assert w3["glue"].pose[:4] == pytest.approx((0.62, 0.13, 0.6095, 0.0))
    assert w3["snacks"].pose[4:] == pytest.approx((0.016, -0.028))
    challenge = load_world("challenge")
    assert len(challenge.names()) == 8 and len(challenge.objects) > 8


def test_bad_world_pose_is_named(tmp_path):
    path = write(tmp_path, "w.yaml", """\
        name: bad
        test_scene_num: 1
        objects:
          - {name: soap, pose: [0.6, 0.0]}
        """)
    with pytest.raises(WorkbookError, match=r"w\.yaml:4: objects\[0\]\.pose"):
        load_world(path)
