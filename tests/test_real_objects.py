"""Issue 19: mesh objects choose their collision shape, objects that will not
stand are refused, and the catalogue hash covers every field and file."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from model_folders import SIZE, catalogue_text, write_obj
from workbook.world import load_catalogue, catalogue_hash
from workbook.base import WorkbookError
from workbook import quick
from workbook.sim import MAX_TILT_DEGREES, check_stands, settle_alone

BOX = "{box: {size: [%g, %g, %g]}}" % SIZE


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "workbook", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=600)


@pytest.fixture
def scan(tmp_path):
    """A folder with the uneven-bottomed scan (OBJ + MTL + PNG) and two
    catalogues of it: hull.yaml (the default collision) and box.yaml."""
    write_obj(tmp_path)
    (tmp_path / "hull.yaml").write_text(catalogue_text("scan.obj", "material_0.png"))
    (tmp_path / "box.yaml").write_text(catalogue_text("scan.obj", "material_0.png", BOX))
    return tmp_path


def test_a_hull_that_tips_is_refused_with_its_tilt_and_the_fix(scan):
    catalogue = load_catalogue(scan / "hull.yaml")
    tilt = settle_alone(catalogue, "scan").tilt
    assert tilt > 45
    with pytest.raises(WorkbookError) as info:
        check_stands(catalogue)
    message = str(info.value)
    assert "scan does not stand" in message and f"{tilt:.1f} degrees" in message
    assert "collision: {box: {size: [" in message and "objects.scan.collision" in message


def test_the_same_mesh_with_a_box_collision_stands_within_1_degree(scan):
    catalogue = load_catalogue(scan / "box.yaml")
    assert catalogue["scan"].collision.kind == "box"
    settled = check_stands(catalogue)["scan"]
    assert settled.tilt < 1.0 and settled.stands and MAX_TILT_DEGREES > 1.0


def test_a_cylinder_collision_stands_and_a_mesh_collision_is_refused(scan):
    (scan / "cyl.yaml").write_text(catalogue_text("scan.obj", None, "{cylinder: {size: [0.05, 0.05, 0.12]}}"))
    assert check_stands(load_catalogue(scan / "cyl.yaml"))["scan"].tilt < 1.0
    (scan / "mesh.yaml").write_text(catalogue_text("scan.obj", None, "mesh"))
    with pytest.raises(WorkbookError, match="objects.scan.collision.*concave mesh collides only when static"):
        load_catalogue(scan / "mesh.yaml")
    (scan / "bad.yaml").write_text(catalogue_text("scan.obj", None, "{cylinder: {size: [0.05, 0.04, 0.12]}}"))
    with pytest.raises(WorkbookError, match="objects.scan.collision.cylinder"):
        load_catalogue(scan / "bad.yaml")


def test_the_catalogue_command_refuses_a_tipping_mesh_in_one_line_and_says_how_each_settled(scan):
    refused = cli("catalogue", "--catalogue", scan / "hull.yaml", "--json")
    assert refused.returncode == 2 and refused.stdout == ""
    assert len(refused.stderr.strip().splitlines()) == 1 and "scan does not stand" in refused.stderr
    other = cli("capture", "--catalogue", scan / "hull.yaml", "--out", scan / "cap", "--samples-per-object", "1")
    assert other.returncode == 2 and "does not stand" in other.stderr and not (scan / "cap").exists()
    accepted = cli("catalogue", "--catalogue", scan / "box.yaml", "--json")
    assert accepted.returncode == 0, accepted.stderr
    entry = json.loads(accepted.stdout)["objects"][0]
    assert entry["collision"] == "box" and entry["settled"]["stands"] and entry["settled"]["tilt_degrees"] < 1.0


def change_one_pixel(path: Path):
    with Image.open(path) as image:
        image = image.convert("RGB")
    r, g, b = image.getpixel((0, 0))
    image.putpixel((0, 0), ((r + 1) % 256, g, b))
    image.save(path)


def test_the_hash_covers_texture_bytes_mesh_bytes_friction_and_the_texture_file(scan):
    base = catalogue_hash(load_catalogue(scan / "box.yaml"))
    assert catalogue_hash(load_catalogue(scan / "box.yaml")) == base
    change_one_pixel(scan / "material_0.png")
    texture_changed = catalogue_hash(load_catalogue(scan / "box.yaml"))
    assert texture_changed != base
    (scan / "scan.obj").write_text((scan / "scan.obj").read_text() + "\n# one more line\n")
    mesh_changed = catalogue_hash(load_catalogue(scan / "box.yaml"))
    assert mesh_changed != texture_changed
    (scan / "f.yaml").write_text(catalogue_text("scan.obj", "material_0.png", BOX) + "    friction: 0.5\n")
    assert catalogue_hash(load_catalogue(scan / "f.yaml")) != mesh_changed
    Image.new("RGB", (8, 8), (200, 10, 10)).save(scan / "other.png")
    (scan / "t.yaml").write_text(catalogue_text("scan.obj", "other.png", BOX))
    assert catalogue_hash(load_catalogue(scan / "t.yaml")) != mesh_changed
    (scan / "c.yaml").write_text(catalogue_text("scan.obj", "material_0.png", "{box: {size: [0.07, 0.05, 0.1]}}"))
    assert catalogue_hash(load_catalogue(scan / "c.yaml")) != mesh_changed


def test_train_refuses_a_capture_after_a_texture_file_changes(scan):
    out = scan / "cap"
    made = cli("capture", "--catalogue", scan / "box.yaml", "--out", out, "--samples-per-object", "1",
               "--workers", "1", "--json")
    assert made.returncode == 0, made.stderr
    change_one_pixel(scan / "material_0.png")
    refused = cli("train", "--catalogue", scan / "box.yaml", "--data", out, "--out", scan / "m.skops", "--json")
    assert refused.returncode == 2 and "made with another catalogue" in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1 and not (scan / "m.skops").exists()


def test_grade_says_not_found_for_a_pick_list_item_the_requests_file_lacks(tmp_path):
    (tmp_path / "output_1.yaml").write_text("object_list: []\n")
    run = cli("grade", tmp_path / "output_1.yaml", "--world", "1")
    assert run.returncode == 0, run.stderr
    rows = [line for line in run.stdout.splitlines() if line.split()[:1] in (["biscuits"], ["soap"], ["soap2"])]
    assert len(rows) == 3 and all("not found" in row for row in rows) and "not requested" not in run.stdout


def test_a_centre_of_mass_is_read_in_the_object_frame_and_refused_outside_the_mesh(scan):
    (scan / "com.yaml").write_text(catalogue_text("scan.obj", None, BOX) + "    yaw: 1.5707963\n"
                                   "    centre_of_mass: [0.01, 0.0, 0.05]\n")
    spec = load_catalogue(scan / "com.yaml")["scan"]
    assert spec.centre_of_mass == (0.01, 0.0, 0.05) and spec.com == pytest.approx((0.0, 0.01, 0.05), abs=1e-6)
    assert load_catalogue(scan / "box.yaml")["scan"].com == pytest.approx((0, 0, load_catalogue(
        scan / "box.yaml")["scan"].height / 2))
    (scan / "out.yaml").write_text(catalogue_text("scan.obj", None, BOX) + "    centre_of_mass: [0.0, 0.0, 0.5]\n")
    with pytest.raises(WorkbookError, match="objects.scan.centre_of_mass.*inside the mesh's bounding box"):
        load_catalogue(scan / "out.yaml")


@pytest.mark.parametrize("yaw", [0.0, 0.7, -1.2])
def test_the_box_fitted_to_a_turned_mesh_has_the_mesh_size_and_turn_and_stands(tmp_path, yaw):
    import trimesh

    from model_folders import scan_mesh
    from workbook.sim import fitted_box
    mesh = scan_mesh()
    mesh.apply_transform(trimesh.transformations.rotation_matrix(yaw, (0, 0, 1)))
    write_obj(tmp_path, mesh=mesh)
    (tmp_path / "hull.yaml").write_text(catalogue_text("scan.obj", "material_0.png"))
    box = fitted_box(load_catalogue(tmp_path / "hull.yaml")["scan"])["box"]
    height = SIZE[2] + 0.012                                         # the scan's sag hangs 12 mm below its rim
    assert box["size"] == pytest.approx((SIZE[0], SIZE[1], height), abs=1.5e-3)
    turn = (box["pose"][5] - yaw + np.pi / 2) % np.pi - np.pi / 2     # a box turned by pi is the same box
    assert abs(turn) < 0.02 and box["pose"][2] == pytest.approx(height / 2, abs=1e-3)
    (tmp_path / "box.yaml").write_text(catalogue_text("scan.obj", "material_0.png", json.dumps({"box": box})))
    assert check_stands(load_catalogue(tmp_path / "box.yaml"))["scan"].tilt < 1.0


REAL_MODELS = Path(__file__).parent / "data" / "real_models"
GRIPPABLE = ("beer", "bowl", "coke_can", "drill", "cricket_ball", "hammer", "plastic_cup", "wood_cube_5cm")


def test_every_gazebo_database_folder_imports_as_it_is_objects_standing_and_furniture_said(tmp_path):
    """Issue 30: the eleven database folders, unedited, in one import: the eight objects stand (the drill
    and the hammer with a box the import fitted, saying why), the tables are named tables and the trash can
    is refused with its reason; the catalogue then passes every command's stand check."""
    folders = sorted(p for p in REAL_MODELS.iterdir() if p.is_dir())
    assert len(folders) == 11
    run = cli("import-models", *folders, "--out", tmp_path / "out" / "catalogue.yaml", "--json")
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout)
    objects = {r["name"]: r for r in result["objects"]}
    assert sorted(objects) == sorted(GRIPPABLE)
    assert all(r["stability"]["stands"] and r["stability"]["tilt_degrees"] < 1.0 for r in objects.values())
    assert {n: objects[n]["shape"] for n in ("beer", "cricket_ball", "wood_cube_5cm")} == {
        "beer": "cylinder", "cricket_ball": "sphere", "wood_cube_5cm": "box"}
    for name in ("drill", "hammer"):   # their hulls tip: a fitted box, and the report says so
        assert any(line.startswith("collision: box fitted to the mesh") for line in objects[name]["adjustments"])
    assert "link.velocity_decay" in objects["cricket_ball"]["ignored"]
    furniture = {f["name"]: f for f in result["furniture"]}
    assert {n: f["kind"] for n, f in furniture.items()} == {
        "table": "table", "cafe_table": "table", "first_2015_trash_can": "refused"}
    assert furniture["cafe_table"]["top"] == pytest.approx(0.775, abs=1e-3)
    assert "not static" in furniture["first_2015_trash_can"]["reason"]
    catalogue = load_catalogue(tmp_path / "out" / "catalogue.yaml")
    assert catalogue["cricket_ball"].shape == "sphere" and catalogue["coke_can"].texture_image is not None
    assert all(s.stands for s in check_stands(catalogue).values())
    text = cli("catalogue", "--catalogue", tmp_path / "out" / "catalogue.yaml")
    assert text.returncode == 0, text.stderr


@pytest.mark.skipif(quick(), reason="full mode only: the import, a capture of 8 x 60 views and training take ~1 min")
def test_the_eight_database_objects_are_captured_and_trained_to_a_cross_validated_accuracy(tmp_path):
    folders = [REAL_MODELS / n for n in ("beer", "bowl", "coke_can", "cordless_drill", "cricket_ball", "hammer",
                                         "plastic_cup", "wood_cube_5cm")]
    catalogue = tmp_path / "catalogue.yaml"
    assert cli("import-models", *folders, "--out", catalogue, "--json").returncode == 0
    captured = cli("capture", "--catalogue", catalogue, "--samples-per-object", 60, "--out", tmp_path / "cap", "--json")
    assert captured.returncode == 0, captured.stderr
    assert json.loads(captured.stdout)["missed"] == 0
    trained = cli("train", "--catalogue", catalogue, "--data", tmp_path / "cap", "--out", tmp_path / "m.skops",
                  "--report", tmp_path / "train", "--json")
    assert trained.returncode == 0, trained.stderr
    cv = json.loads(trained.stdout)["cv"]
    print(f"CV {cv['mean']:.4f} +/- {cv['std']:.4f}")   # 0.975 +/- 0.008 when written (60 views per object)
    assert cv["mean"] >= 0.95
