"""Issue 19: `import-models` reads Gazebo model folders and plain meshes the
tests make (tests/model_folders.py) into a catalogue that loads and stands."""
import json
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from model_folders import SIZE, gazebo_folder, scan_mesh, texture_image, textured_dae
from workbook.world import load_catalogue
from workbook.base import WorkbookError
from workbook.jobs import import_models


def cli(*args):
    return subprocess.run([sys.executable, "-m", "workbook", *map(str, args)], capture_output=True, text=True,
                          timeout=600)


def test_a_dae_with_its_texture_and_an_sdf_box_with_a_pose_becomes_a_box_collision_that_stands(tmp_path):
    gazebo_folder(tmp_path, "tin", "dae", pose="0.01 0 0.06 0 0 0.3")
    result = import_models([tmp_path / "tin"], tmp_path / "out" / "cat.yaml")
    report = result["objects"][0]
    assert report["texture"] == [128, 128] and report["faces"] == len(scan_mesh().faces)
    assert report["mass"] == 0.25 and report["collision"] == "box from the SDF"
    assert report["stability"]["stands"] and report["stability"]["tilt_degrees"] < 1.0
    spec = load_catalogue(tmp_path / "out" / "cat.yaml")["tin"]
    assert spec.texture_image.name == "tin.png" and spec.mass == 0.25
    assert spec.collision.kind == "box" and spec.collision.size == pytest.approx(SIZE)
    # the SDF pose is in the link frame; the entry's is in the object's (footprint centre, lowest point)
    offset = -spec.mesh_offset[0], -spec.mesh_offset[1], -spec.mesh_offset[2]
    assert spec.collision.pose[:3] == pytest.approx((0.01 - offset[0], -offset[1], 0.06 - offset[2]), abs=1e-5)
    assert spec.collision.pose[3:] == pytest.approx((0, 0, 0.3), abs=1e-6)
    assert spec.size == pytest.approx(report["extents"], abs=1e-3)   # scale and orientation kept


def test_an_obj_with_its_mtl_and_an_ogre_script_texture_are_found_and_a_tipping_hull_gets_a_fitted_box(tmp_path):
    gazebo_folder(tmp_path, "tin_mtl", "obj", texture="mtl", box=False)
    gazebo_folder(tmp_path, "tin_ogre", "obj", texture="ogre")
    (tmp_path / "tin_ogre" / "materials" / "textures" / "tin.png").rename(
        tmp_path / "tin_ogre" / "materials" / "textures" / "tin_diffuse.png")
    result = import_models([tmp_path / "tin_mtl", tmp_path / "tin_ogre"], tmp_path / "out" / "cat.yaml")
    mtl, ogre = result["objects"]
    assert mtl["texture"] == [128, 128] and ogre["texture"] == [128, 128]
    # the SDF gives no collision and the hull tips on the uneven underside: the importer fits a box, which stands
    assert mtl["collision"].startswith("box fitted to the mesh, since its hull tips")
    assert mtl["hull_stability"]["tilt_degrees"] > 45 and not mtl["hull_stability"]["stands"]
    assert mtl["stability"]["stands"] and mtl["stability"]["tilt_degrees"] < 1.0
    spec = load_catalogue(tmp_path / "out" / "cat.yaml")["tin_mtl"]
    # fitted to the mesh as it stands: its extents (the sag included), centred on the footprint, not turned
    # (to within the 0.3 mm jitter of the mesh's sides, which tilts the smallest rectangle a little)
    assert spec.collision.kind == "box" and spec.collision.size == pytest.approx(spec.size, abs=5e-4)
    assert spec.collision.pose == pytest.approx((0, 0, spec.size[2] / 2, 0, 0, 0), abs=0.01)
    assert ogre["collision"] == "box from the SDF" and ogre["stability"]["stands"] and "hull_stability" not in ogre


@pytest.mark.parametrize("break_it, says", [
    (lambda f: (f / "model.sdf").unlink(), "no model.sdf"),
    (lambda f: (f / "meshes" / "tin_diffuse.png").unlink(), "names the texture 'tin_diffuse.png', which is not there"),
    (lambda f: (f / "meshes" / "tin.dae").write_text("<COLLADA>not a mesh"), "cannot read this mesh"),
    (lambda f: (f / "model.sdf").write_text("<sdf><model name='tin'><link><inertial><mass>heavy</mass>"),
     "not a readable SDF"),
])
def test_a_broken_folder_is_refused_in_one_line_naming_the_file_and_nothing_is_written(tmp_path, break_it, says):
    folder = gazebo_folder(tmp_path, "tin", "dae")
    break_it(folder)
    out = tmp_path / "out"
    run = cli("import-models", folder, "--out", out / "cat.yaml", "--json")
    assert run.returncode == 2 and run.stdout == "", run.stderr
    assert len(run.stderr.strip().splitlines()) == 1 and says in run.stderr and str(folder) in run.stderr
    assert not out.exists()


def test_plain_obj_glb_and_stl_files_import_with_a_size_and_are_refused_without(tmp_path):
    mesh = scan_mesh()
    mesh.export(tmp_path / "cup.glb")
    trimesh.creation.cylinder(radius=0.03, height=0.1).export(tmp_path / "can.obj")
    trimesh.creation.box(extents=(0.04, 0.1, 0.05)).export(tmp_path / "block.stl")
    refused = cli("import-models", tmp_path / "cup.glb", "--out", tmp_path / "out" / "cat.yaml")
    assert refused.returncode == 2 and "--size" in refused.stderr
    run = cli("import-models", tmp_path / "cup.glb", tmp_path / "can.obj", tmp_path / "block.stl", "--size", "0.15",
              "--out", tmp_path / "out" / "cat.yaml", "--json")
    assert run.returncode == 0, run.stderr
    cup, can, block = json.loads(run.stdout)["objects"]
    assert max(cup["extents"]) == pytest.approx(0.15, abs=1e-4) and cup["texture"] == [128, 128]
    assert max(can["extents"]) == pytest.approx(0.15, abs=1e-4) and can["stability"]["stands"]
    assert block["extents"] == pytest.approx([0.06, 0.15, 0.075], abs=1e-4) and block["texture"] is None
    assert load_catalogue(tmp_path / "out" / "cat.yaml").names == ["cup", "can", "block"]


def test_a_dae_naming_a_missing_image_is_refused(tmp_path):
    textured_dae(scan_mesh(), tmp_path / "m.dae", "gone.png", image=False)
    with pytest.raises(WorkbookError, match="gone.png"):
        import_models([tmp_path / "m.dae"], tmp_path / "out.yaml", size=0.1)


def test_the_shipped_tea_tin_stands_with_its_sdf_box_and_tips_as_its_hull(tmp_path):
    from workbook.world import DATA_DIR
    from workbook.sim import check_stands
    result = import_models([DATA_DIR / "models" / "tea_tin"], tmp_path / "cat.yaml")
    report = result["objects"][0]
    assert report["name"] == "tea_tin" and report["texture"] == [128, 128] and report["collision"] == "box from the SDF"
    assert report["stability"]["stands"] and report["stability"]["tilt_degrees"] < 1.0
    text = (tmp_path / "cat.yaml").read_text()
    start = text.index("    collision:")
    end = text.index("    texture_image:")
    (tmp_path / "hull.yaml").write_text(text[:start] + "    collision: hull\n" + text[end:])
    with pytest.raises(WorkbookError, match="tea_tin does not stand: alone on the table it tips"):
        check_stands(load_catalogue(tmp_path / "hull.yaml"))


def test_a_model_in_millimetres_is_refused_before_anything_is_written(tmp_path):
    folder = gazebo_folder(tmp_path, "tin", "dae")
    sdf = folder / "model.sdf"
    sdf.write_text(sdf.read_text().replace("</uri></mesh>", "</uri><scale>1000 1000 1000</scale></mesh>", 1))
    with pytest.raises(WorkbookError, match="in millimetres"):
        import_models([folder], tmp_path / "out" / "cat.yaml")
    assert not (tmp_path / "out").exists()


def _can_folder(root, unit='<unit meter="0.001" name="mm"/>', meter=0.001):
    """A Gazebo folder shaped like osrf/gazebo_models' coke_can: a 0.066 x
    0.066 x 0.124 m can whose DAE is in units of `meter` metres (`unit`), says Y_UP while its data is z up, and names its
    texture as ../materials/textures/can.png, beside a second image; the
    model.config names an older SDF first (present, with another mass) and one
    that is not there, as real configs do."""
    folder = root / "can"
    (folder / "meshes").mkdir(parents=True)
    (folder / "materials" / "textures").mkdir(parents=True)
    can = trimesh.creation.cylinder(radius=0.033 / meter, height=0.124 / meter, sections=24)   # z up
    can.apply_translation((0, 0, 0.245 / meter))                                             # off the origin
    can.visual = trimesh.visual.TextureVisuals(uv=(can.vertices[:, :2] - can.vertices[:, :2].min()) * meter / 0.066)
    textured_dae(can, folder / "meshes" / "can.dae", "../materials/textures/can.png")
    dae = folder / "meshes" / "can.dae"
    text = dae.read_text()
    assert "<up_axis>Y_UP</up_axis>" in text
    dae.write_text(text.replace("<up_axis>Y_UP</up_axis>", f"{unit}<up_axis>Y_UP</up_axis>", 1))
    texture_image(1).save(folder / "materials" / "textures" / "label_back.png")
    sdf = ("<?xml version='1.0'?><sdf version='{v}'><model name='can'><link name='link'>"
           "<inertial><mass>{m}</mass></inertial><visual name='v'><pose>0 0 -0.46 0 0 0</pose><geometry><mesh>"
           "<uri>model://can/meshes/can.dae</uri></mesh></geometry></visual></link></model></sdf>\n")
    (folder / "model-1_2.sdf").write_text(sdf.format(v="1.2", m=0.1))
    (folder / "model.sdf").write_text(sdf.format(v="1.4", m=0.39))
    (folder / "model.config").write_text(
        "<?xml version='1.0'?><model><name>Can</name><sdf version='1.2'>model-1_2.sdf</sdf>"
        "<sdf version='1.3'>model-1_3.sdf</sdf><sdf version='1.4'>model.sdf</sdf></model>\n")
    return folder


def test_a_dae_in_millimetres_is_scaled_by_its_unit_keeps_z_up_and_finds_its_relative_texture(tmp_path):
    # osrf/gazebo_models coke_can/meshes/coke_can.dae: <unit meter="0.001">, <up_axis>Y_UP</up_axis> with z-up
    # data, <init_from>../materials/textures/coke_can.png</init_from>; its model.config names model-1_2.sdf first
    result = import_models([_can_folder(tmp_path)], tmp_path / "out" / "cat.yaml")
    report = result["objects"][0]
    assert report["extents"] == pytest.approx([0.066, 0.066, 0.124], abs=1e-3)   # metres, upright as Gazebo shows it
    assert report["texture"] == [128, 128] and report["mass"] == 0.39             # the DAE's image; the newest SDF
    assert report["stability"]["stands"]
    spec = load_catalogue(tmp_path / "out" / "cat.yaml")["can"]
    assert spec.size == pytest.approx([0.066, 0.066, 0.124], abs=1e-3)


def test_a_dae_in_inches_is_scaled_and_a_config_naming_no_present_sdf_falls_back_to_model_sdf(tmp_path):
    # osrf/gazebo_models hammer/meshes/hammer.dae: <unit name="inch" meter="0.0254"/>; cordless_drill's
    # model.config names model-1_2.sdf and model-1_4.sdf, which the folder does not hold
    folder = _can_folder(tmp_path, unit='<unit name="inch" meter="0.0254"/>', meter=0.0254)
    (folder / "model-1_2.sdf").unlink()
    (folder / "model.config").write_text("<?xml version='1.0'?><model><sdf version='1.2'>model-1_2.sdf</sdf></model>")
    report = import_models([folder], tmp_path / "out" / "cat.yaml")["objects"][0]
    assert report["extents"] == pytest.approx([0.066, 0.066, 0.124], abs=1e-3) and report["mass"] == 0.39


def test_the_sdf_inertial_pose_becomes_the_centre_of_mass_and_the_physics_uses_it(tmp_path):
    import pybullet as pb

    from workbook.sim import build_scene
    from workbook.view import object_node_transform
    from workbook.world import Placement, load_world
    folder = gazebo_folder(tmp_path, "tin", "dae")
    sdf = folder / "model.sdf"
    sdf.write_text(sdf.read_text().replace("<inertial>", "<inertial><pose>0.02 -0.01 0.03 0 0 0.5</pose>"))
    report = import_models([folder], tmp_path / "out" / "cat.yaml")["objects"][0]
    catalogue = load_catalogue(tmp_path / "out" / "cat.yaml")
    spec = catalogue["tin"]
    link_origin = -spec.mesh_offset[0], -spec.mesh_offset[1], -spec.mesh_offset[2]   # in the object's frame
    expected = (0.02 - link_origin[0], -0.01 - link_origin[1], 0.03 - link_origin[2])
    assert report["centre_of_mass"] == pytest.approx(expected, abs=1e-6)
    assert spec.centre_of_mass == pytest.approx(expected, abs=1e-6)
    world = load_world(1)
    world.objects = [Placement("tin", (0.6, 0.0, world.tables["main"].height + 0.001, 0.0, 0.0, 0.0))]
    with build_scene(world, catalogue, settle=0.5, robot=False) as scene:
        com, quat = pb.getBasePositionAndOrientation(scene.bodies["tin"], physicsClientId=scene.client)
        origin, _ = scene.object_pose("tin")
        low, high = pb.getAABB(scene.bodies["tin"], physicsClientId=scene.client)
        node = object_node_transform(scene, "tin")
    R = np.array(pb.getMatrixFromQuaternion(quat)).reshape(3, 3)
    assert np.asarray(com) - origin == pytest.approx(R @ np.asarray(expected), abs=1e-6)   # PyBullet's body at it
    assert R[2, 2] > np.cos(np.radians(1.0))                                              # still standing
    # The viewers draw the tin where the physics holds it: its node over the middle of its collision box
    # (it was drawn at the centre of mass, 2 cm aside), half the mesh's height above its footprint.
    assert node[:2, 3] == pytest.approx((np.asarray(low[:2]) + np.asarray(high[:2])) / 2, abs=0.002)
    assert node[2, 3] == pytest.approx(origin[2] + spec.height / 2, abs=0.002)


@pytest.mark.parametrize("old, new, marker, field", [
    ("<mass>0.25</mass>", "<mass>heavy</mass>", "<mass>", "link.inertial.mass"),
    ("<mass>0.25</mass>", "<mass>-1</mass>", "<mass>", "link.inertial.mass"),
    ("<pose>0 0 0.06 0 0 0</pose>", "<pose>0 0 0.06</pose>", "<pose>", "collision.pose"),
    ("<size>0.07 0.05 0.12</size>", "<size>0.07 nan 0.12</size>", "<size>", "collision.box.size"),
    ("<uri>model://tin/meshes/tin.dae</uri>", "<uri>model://tin/meshes/gone.dae</uri>", "<uri>", "mesh.uri"),
    ("</link></model>", "</link></model", "</sdf>", None),        # not well-formed: the parser stops at </sdf>
])
def test_a_bad_sdf_value_is_refused_with_its_line(tmp_path, old, new, marker, field):
    """The SDF written one element a line, as Gazebo's are: each refusal names model.sdf, the line of the
    element at fault (or where the parser stopped) and the field."""
    folder = gazebo_folder(tmp_path, "tin", "dae")
    sdf = folder / "model.sdf"
    text = sdf.read_text().replace("><", ">\n<").replace(old.replace("><", ">\n<"), new.replace("><", ">\n<"))
    assert new.split(">")[0] in text
    sdf.write_text(text)
    line = text[:text.index(marker, text.index(new.split(">")[0]))].count("\n") + 1
    run = cli("import-models", folder, "--out", tmp_path / "out" / "cat.yaml", "--json")
    assert run.returncode == 2 and run.stdout == "" and len(run.stderr.strip().splitlines()) == 1, run.stderr
    assert f"{sdf}:{line}:" in run.stderr, (line, run.stderr)
    assert field is None or field in run.stderr
    assert not (tmp_path / "out").exists()


def test_a_centre_of_mass_far_outside_the_mesh_moves_to_the_mesh_own_with_a_line_in_the_report(tmp_path):
    folder = gazebo_folder(tmp_path, "tin", "dae")
    sdf = folder / "model.sdf"
    sdf.write_text(sdf.read_text().replace("<inertial>", "<inertial><pose>0 0 0.5 0 0 0</pose>"))
    run = cli("import-models", folder, "--out", tmp_path / "out" / "cat.yaml", "--json")
    assert run.returncode == 0, run.stderr
    report = json.loads(run.stdout)["objects"][0]
    assert any(line.startswith("centre of mass: the SDF's [0.0, 0.0, 0.5] m") and "outside the mesh" in line
               for line in report["adjustments"]), report["adjustments"]
    spec = load_catalogue(tmp_path / "out" / "cat.yaml")["tin"]
    assert spec.centre_of_mass[2] == pytest.approx(report["centre_of_mass"][2]) and 0.04 < spec.centre_of_mass[2] < 0.08


@pytest.mark.parametrize("shape, geometry, size", [
    ("box", "<box><size>0.05 0.06 0.07</size></box>", (0.05, 0.06, 0.07)),
    ("cylinder", "<cylinder><radius>0.03</radius><length>0.1</length></cylinder>", (0.06, 0.06, 0.1)),
    ("sphere", "<sphere><radius>0.0375</radius></sphere>", (0.075, 0.075, 0.075)),
])
def test_an_sdf_primitive_visual_becomes_the_catalogue_shape_that_stands_and_is_drawn(tmp_path, shape, geometry, size):
    from workbook.sim import build_scene
    from workbook.world import Placement, load_world
    folder = gazebo_folder(tmp_path, "tin", "dae")
    sdf = folder / "model.sdf"
    text = sdf.read_text()
    start, end = text.index("<visual"), text.index("</visual>") + len("</visual>")
    sdf.write_text(text[:start] + f"<visual name='v'><geometry>{geometry}</geometry><material><script>"
                   "<name>Gazebo/Red</name></script></material></visual>" + text[end:])
    report = import_models([folder], tmp_path / "out" / "cat.yaml")["objects"][0]
    assert report["shape"] == shape and report["stability"]["stands"] and "Gazebo/Red" in report["texture"]
    spec = load_catalogue(tmp_path / "out" / "cat.yaml")["tin"]
    assert spec.shape == shape and spec.size == pytest.approx(size) and spec.texture.colours[0][0] > 0.7
    assert not (tmp_path / "out" / "tin").exists()           # nothing to convert: the catalogue draws it
    world = load_world(1)
    world.objects = [Placement("tin", (0.6, 0.0, world.tables["main"].height + 0.001, 0.0, 0.0, 0.0))]
    with build_scene(world, load_catalogue(tmp_path / "out" / "cat.yaml"), settle=0.5, robot=False) as scene:
        import pybullet as pb
        low, high = pb.getAABB(scene.bodies["tin"], physicsClientId=scene.client)
        shape_data = pb.getVisualShapeData(scene.bodies["tin"], physicsClientId=scene.client)
    assert np.asarray(high) - np.asarray(low) == pytest.approx(size, abs=0.003) and len(shape_data) == 1
    assert low[2] == pytest.approx(world.tables["main"].height, abs=0.003)


def test_gazebo_quirks_are_read_as_gazebo_reads_them_and_what_is_not_used_is_listed(tmp_path):
    """A blank line and a byte-order mark before the declaration, a comment, a plugin, an unknown element and
    SDF 1.9 poses (degrees, a quaternion): imported, the plugin and the unknown element listed as ignored."""
    folder = gazebo_folder(tmp_path, "tin", "dae", pose="0.01 0 0.06 0 0 0.3")
    sdf = folder / "model.sdf"
    text = sdf.read_text().replace("version='1.6'", "version='1.9'").replace(
        "<pose>0.01 0 0.06 0 0 0.3</pose>", f"<pose degrees='true'>0.01 0 0.06 0 0 {np.degrees(0.3)}</pose>")
    text = text.replace("<link name='link'>", "<!-- a comment --><plugin name='grip' filename='libgrip.so'>"
                        "<x>1</x></plugin><link name='link'><velocity_decay><linear>0</linear></velocity_decay>")
    sdf.write_bytes(b"\xef\xbb\xbf\n\n  " + text.encode())
    (folder / "model.config").write_text("\n" + (folder / "model.config").read_text())
    report = import_models([folder], tmp_path / "out" / "cat.yaml")["objects"][0]
    assert "model.plugin grip (libgrip.so)" in report["ignored"] and "link.velocity_decay" in report["ignored"]
    spec = load_catalogue(tmp_path / "out" / "cat.yaml")["tin"]
    assert spec.collision.kind == "box" and spec.collision.pose[5] == pytest.approx(0.3, abs=1e-6)
    sdf.write_text(sdf.read_text().replace("<pose degrees='true'>0.01 0 0.06 0 0 17.188733853924695</pose>",
                                           "<pose rotation_format='quat_xyzw'>0.01 0 0.06 0 0 0.149438 0.988771</pose>"))
    import_models([folder], tmp_path / "out2" / "cat.yaml")
    assert load_catalogue(tmp_path / "out2" / "cat.yaml")["tin"].collision.pose[5] == pytest.approx(0.3, abs=1e-5)
    sdf.write_text("\n\n" + text.replace("</link></model>", "</link></model"))   # broken: line 3 after 2 blank
    run = cli("import-models", folder, "--out", tmp_path / "out3" / "cat.yaml")
    assert run.returncode == 2 and f"{sdf}:3:" in run.stderr and len(run.stderr.strip().splitlines()) == 1


def test_a_centre_of_mass_at_the_base_is_used_as_given_when_the_object_stands(tmp_path):
    folder = gazebo_folder(tmp_path, "tin", "dae")
    sdf = folder / "model.sdf"
    # the link origin 1.5 mm below the mesh's lowest point, as the original exercise's SDFs put it
    sdf.write_text(sdf.read_text().replace("<inertial>", "<inertial><pose>0 0 -0.0135 0 0 0</pose>"))
    report = import_models([folder], tmp_path / "out" / "cat.yaml")["objects"][0]
    assert report["centre_of_mass"][2] == pytest.approx(-0.0015, abs=1e-4) and report["stability"]["stands"]
    assert report["adjustments"] == [] and report["collision"] == "box from the SDF"


def test_an_sdf_box_that_tips_with_its_centre_of_mass_is_replaced_until_the_object_stands(tmp_path):
    """The SDF's box is a thin slab under one side and the centre of mass sits at the mesh's edge across it:
    the import moves the centre of mass to the mesh's own, then tries the fitted box, and says so."""
    folder = gazebo_folder(tmp_path, "tin", "dae", pose="0.03 0 0.06 0 0 0")
    sdf = folder / "model.sdf"
    text = sdf.read_text().replace(f"<size>{SIZE[0]} {SIZE[1]} {SIZE[2]}</size>", "<size>0.01 0.05 0.12</size>")
    sdf.write_text(text.replace("<inertial>", "<inertial><pose>-0.035 0 0.0 0 0 0</pose>"))
    report = import_models([folder], tmp_path / "out" / "cat.yaml")["objects"][0]
    assert report["stability"]["stands"] and report["stability"]["tilt_degrees"] < 1.0
    assert report["tries"][0]["tilt_degrees"] > 5 and len(report["tries"]) >= 2
    lines = report["adjustments"]
    assert lines[0].startswith("centre of mass: the mesh's own centre of mass, since the SDF's lies at its edge")
    assert any(line.startswith("collision: box fitted to the mesh") for line in lines), lines
    spec = load_catalogue(tmp_path / "out" / "cat.yaml")["tin"]
    assert spec.collision.size == pytest.approx(spec.size, abs=0.002)


def test_still_refused_in_one_line_a_mesh_with_no_faces(tmp_path):
    folder = gazebo_folder(tmp_path, "tin", "obj", texture="mtl")
    (folder / "meshes" / "tin.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    run = cli("import-models", folder, "--out", tmp_path / "out" / "cat.yaml", "--json")
    assert run.returncode == 2 and run.stdout == "" and len(run.stderr.strip().splitlines()) == 1, run.stderr
    assert "tin.obj" in run.stderr and ("no faces" in run.stderr or "cannot read" in run.stderr)
    assert not (tmp_path / "out").exists()


def test_a_texture_the_dae_names_is_found_in_materials_textures_and_refused_if_nowhere(tmp_path):
    folder = gazebo_folder(tmp_path, "tin", "dae")
    (folder / "materials" / "textures").mkdir(parents=True)
    (folder / "meshes" / "tin_diffuse.png").rename(folder / "materials" / "textures" / "tin_diffuse.png")
    report = import_models([folder], tmp_path / "out" / "cat.yaml")["objects"][0]
    assert report["texture"] == [128, 128]
    (folder / "materials" / "textures" / "tin_diffuse.png").unlink()
    run = cli("import-models", folder, "--out", tmp_path / "out2" / "cat.yaml", "--json")
    assert run.returncode == 2 and len(run.stderr.strip().splitlines()) == 1
    assert "names the texture 'tin_diffuse.png', which is not there (nor in" in run.stderr
    assert not (tmp_path / "out2").exists()


# --- a crafted folder names files elsewhere on the disk, or is too big (issue 19, untrusted input) ---------

def _secret_png(root):
    """An image outside the folder of model folders: a crafted model must not get it read or copied."""
    outside = root / "elsewhere"
    outside.mkdir()
    texture_image(3).save(outside / "secret.png")
    return outside / "secret.png"


def test_a_model_naming_files_outside_its_folders_is_refused_in_one_line_and_nothing_is_written(tmp_path):
    models = tmp_path / "models"
    secret = _secret_png(tmp_path)
    cases = []
    f = gazebo_folder(models, "dae_up", "dae")                    # the DAE's <image> climbs out
    dae = f / "meshes" / "tin.dae"
    dae.write_text(dae.read_text().replace("tin_diffuse.png", "../../../elsewhere/secret.png"))
    cases.append((f, "texture"))
    f = gazebo_folder(models, "file_uri", "dae")                  # the SDF names a mesh by an absolute file://
    elsewhere_mesh = tmp_path / "elsewhere" / "tin.dae"
    textured_dae(scan_mesh(), elsewhere_mesh, "tin_diffuse.png")
    sdf = f / "model.sdf"
    sdf.write_text(sdf.read_text().replace("model://file_uri/meshes/tin.dae", f"file://{elsewhere_mesh}"))
    cases.append((f, "visual.geometry.mesh.uri"))
    f = gazebo_folder(models, "model_up", "dae")                  # model://../ climbs out of the models folder
    sdf = f / "model.sdf"
    sdf.write_text(sdf.read_text().replace("model://model_up/meshes/tin.dae", "model://../elsewhere/tin.dae"))
    cases.append((f, "visual.geometry.mesh.uri"))
    f = gazebo_folder(models, "mtl_up", "obj", texture="mtl", box=False)   # the OBJ's mtllib climbs out
    (tmp_path / "elsewhere" / "x.mtl").write_text(f"newmtl m\nmap_Kd {secret}\n")
    obj = f / "meshes" / "tin.obj"
    obj.write_text("\n".join("mtllib ../../../elsewhere/x.mtl" if line.startswith("mtllib") else line
                             for line in obj.read_text().splitlines()))
    cases.append((f, "mtllib"))
    f = gazebo_folder(models, "config_up", "dae")                 # model.config names an SDF elsewhere
    (tmp_path / "elsewhere" / "model.sdf").write_text((f / "model.sdf").read_text())
    (f / "model.config").write_text("<?xml version='1.0'?><model><name>x</name>"
                                    "<sdf version='1.7'>../../elsewhere/model.sdf</sdf></model>\n")
    cases.append((f, "sdf"))
    for folder, field in cases:
        out = tmp_path / "out" / folder.name
        run = cli("import-models", folder, "--out", out / "cat.yaml", "--json")
        assert run.returncode == 2 and run.stdout == "", (folder.name, run.stderr)
        line = run.stderr.strip()
        assert len(line.splitlines()) == 1 and "refusing a file outside" in line and field in line, (folder.name, line)
        assert not out.exists(), folder.name


def test_a_mesh_with_too_many_faces_is_refused_before_anything_is_written(tmp_path, monkeypatch):
    from workbook.jobs import _mesh_files
    folder = gazebo_folder(tmp_path, "tin", "dae")
    monkeypatch.setattr(_mesh_files, "MAX_FACES", len(scan_mesh().faces) - 1)
    with pytest.raises(WorkbookError, match="faces, more than .* simplify the mesh") as caught:
        import_models([folder], tmp_path / "out" / "cat.yaml")
    assert "tin.dae" in str(caught.value) and not (tmp_path / "out").exists()


def test_a_catalogue_refused_when_it_is_loaded_leaves_nothing_beside_the_output(tmp_path, monkeypatch):
    # The converted files and the catalogue are checked (loaded, settled) in a scratch folder and moved into
    # place only then: a refusal at that point (here: a catalogue check that fails) leaves nothing behind.
    from workbook.jobs import _importer as importer
    folder = gazebo_folder(tmp_path, "tin", "dae")
    out = tmp_path / "out"
    out.mkdir()
    (out / "mine.txt").write_text("the user's own file")

    def refuse(path):
        raise WorkbookError("a check that fails", file=path)
    monkeypatch.setattr(importer, "load_catalogue", refuse)
    with pytest.raises(WorkbookError, match="a check that fails"):
        import_models([folder], out / "cat.yaml")
    assert sorted(p.name for p in out.iterdir()) == ["mine.txt"]


def test_an_object_that_tips_however_it_is_set_up_is_refused_saying_what_each_try_did(tmp_path, monkeypatch):
    # The physics stubbed to tip every try by 30 degrees: the import runs the whole list (the SDF's box, the
    # fitted box, the hull) and then refuses in one line naming each try and what to write; nothing is written.
    from workbook.jobs import _import_physics
    from workbook.sim import Settled
    tipping = lambda catalogue, name, *a: Settled(name, 30.0, 0.01, False)   # noqa: E731
    monkeypatch.setattr(_import_physics, "settle_alone", tipping)
    monkeypatch.setattr(_import_physics, "settle_catalogue", lambda c, *a: {s.name: tipping(c, s.name) for s in c})
    folder = gazebo_folder(tmp_path, "tin", "dae")
    with pytest.raises(WorkbookError) as caught:
        import_models([folder], tmp_path / "out" / "cat.yaml")
    message = str(caught.value)
    assert "tin does not stand however the import sets it up (box tips 30.0 deg; box tips 30.0 deg; hull tips" in message
    assert "collision: {box: {size: [x, y, z]}}" in message and len(message.splitlines()) == 1
    assert not (tmp_path / "out" / "cat.yaml").exists() and not (tmp_path / "out" / "tin").exists()
