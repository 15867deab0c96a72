"""Issue 30: `import-world` turns a Gazebo world file (tests/data/gazebo_world/tabletop.world, written by
hand to the SDF specification, of Gazebo database objects on a table) into a catalogue and a world YAML
the workbook runs, with the original exercise's dropbox.yaml and a pick list."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

from workbook.world import load_catalogue, load_world

DATA = Path(__file__).parent / "data"
WORLD = DATA / "gazebo_world" / "tabletop.world"
MODELS = DATA / "real_models"
SAMPLES = 60   # views per object for the end-to-end run: three objects, 180 views


def cli(*args):
    return subprocess.run([sys.executable, "-m", "workbook", *map(str, args)], capture_output=True, text=True,
                          timeout=1800)


def imported_world(out: Path) -> dict:
    run = cli("import-world", WORLD, "--models", MODELS, "--dropbox", DATA / "gazebo_world" / "dropbox.yaml",
              "--pick-list", DATA / "gazebo_world" / "pick_list.yaml", "--out", out, "--json")
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout)


def test_a_gazebo_world_maps_its_table_objects_state_poses_and_drop_boxes(tmp_path):
    result = imported_world(tmp_path / "w")
    placed = {p["name"]: p["pose"] for p in result["placed"]}
    assert sorted(placed) == ["coke_can", "plastic_cup", "wood_cube_5cm"]   # inline plastic_cup_0: its folder's name
    assert placed["wood_cube_5cm"] == pytest.approx([0.62, 0.0, 0.61, 0.4], abs=1e-4)   # <state> wins over <include>
    assert placed["coke_can"][:2] == pytest.approx([0.55, -0.2], abs=0.01)          # the mesh's footprint centre
    assert placed["plastic_cup"][2] == 0.61   # inline, its link pose applied: 7.7 mm into the top, put on it
    assert any(n.startswith("plastic_cup: its origin 0.602") and n.endswith("put on main's top at 0.61 m")
               for n in result["placement_notes"])
    assert result["tables"] == {"main": {"centre": [0.6, 0.0], "size": [0.55, 1.0], "height": 0.61, "yaw": 0.0}}
    assert result["boxes"] == ["left", "right"]
    not_used = " | ".join(result["not_used"])
    assert "model://sun" in not_used and "light lamp" in not_used and "plugin recorder" in not_used
    world = load_world(tmp_path / "w" / "world.yaml")
    catalogue = load_catalogue(tmp_path / "w" / "catalogue.yaml")
    world.check_names(catalogue, None)
    assert [b.group for b in world.boxes] == ["red", "green"] and world.test_scene_num == 7
    assert catalogue["wood_cube_5cm"].shape == "box" and catalogue["coke_can"].shape == "mesh"


@pytest.mark.parametrize("change, says", [
    (lambda t: t.replace("model://coke_can", "model://no_such_can"), "model://no_such_can is in none of"),
    (lambda t: t.replace("</world>", "</wrld>"), "not a readable Gazebo world"),
    (lambda t: t.replace("<pose>0.55 -0.2 0.61 0 0 0</pose>", "<pose>0.55 -0.2</pose>"), "include.pose"),
])
def test_a_bad_world_is_refused_in_one_line_naming_the_file(tmp_path, change, says):
    bad = tmp_path / "bad.world"
    bad.write_text(change(WORLD.read_text()))
    run = cli("import-world", bad, "--models", MODELS, "--out", tmp_path / "w", "--json")
    assert run.returncode == 2 and run.stdout == "" and len(run.stderr.strip().splitlines()) == 1, run.stderr
    assert str(bad) in run.stderr and says in run.stderr and not (tmp_path / "w" / "world.yaml").exists()


def test_the_imported_world_runs_end_to_end_every_object_recognised_and_placed(tmp_path):
    """import-world, then capture and train on the imported catalogue, then `run` the world with its pick
    list: the three database objects recognised and each placed in its box."""
    out = tmp_path / "w"
    imported_world(out)
    catalogue = out / "catalogue.yaml"
    captured = cli("capture", "--catalogue", catalogue, "--samples-per-object", SAMPLES, "--out", tmp_path / "cap",
                   "--json")
    assert captured.returncode == 0, captured.stderr
    trained = cli("train", "--catalogue", catalogue, "--data", tmp_path / "cap", "--out", tmp_path / "m.skops",
                  "--report", tmp_path / "train", "--json")
    assert trained.returncode == 0, trained.stderr
    cv = json.loads(trained.stdout)["cv"]
    print(f"CV {cv['mean']:.4f} +/- {cv['std']:.4f}")
    ran = cli("run", "--world", out / "world.yaml", "--catalogue", catalogue, "--model", tmp_path / "m.skops",
              "--pick-list", out / "pick_list.yaml", "--out", tmp_path / "run", "--json")
    assert ran.returncode == 0, ran.stderr
    total = json.loads(ran.stdout)["total"]
    print("placed", total["placed_correctly"], "of", total["requested"])
    assert total["requested"] == 3 and total["placed_correctly"] == 3 and total["knocked_off"] == 0


def _open_box(name: str, y: float) -> str:
    """An inline static model: a 0.4 x 0.3 x 0.3 m box open at the top, its floor at 0.305 m, at (0, y)."""
    panels = [("0.4 0.3 0.01", "0 0 0.005"), ("0.01 0.3 0.3", "0.195 0 0.15"), ("0.01 0.3 0.3", "-0.195 0 0.15"),
              ("0.4 0.01 0.3", "0 0.145 0.15"), ("0.4 0.01 0.3", "0 -0.145 0.15")]
    collisions = "".join(f"<collision name='p{i}'><pose>{pose} 0 0 0</pose><geometry><box><size>{size}</size></box>"
                         f"</geometry></collision><visual name='p{i}'><pose>{pose} 0 0 0</pose><geometry><box><size>"
                         f"{size}</size></box></geometry></visual>" for i, (size, pose) in enumerate(panels))
    return (f"<model name='{name}'><static>true</static><pose>0 {y} 0.305 0 0 0</pose><link name='link'>"
            f"{collisions}</link></model>")


def test_without_a_dropbox_yaml_static_open_containers_become_the_drop_boxes(tmp_path):
    world = tmp_path / "boxes.world"
    world.write_text(WORLD.read_text().replace("<state world_name", _open_box("bin_a", 0.71)
                                               + _open_box("bin_b", -0.71) + "<state world_name"))
    run = cli("import-world", world, "--models", MODELS, "--out", tmp_path / "w", "--json")
    assert run.returncode == 0, run.stderr
    loaded = load_world(tmp_path / "w" / "world.yaml")
    boxes = {b.name: b for b in loaded.boxes}
    assert sorted(boxes) == ["bin_a", "bin_b"] and boxes["bin_a"].arm == "left" and boxes["bin_b"].group == "green"
    assert boxes["bin_a"].position == pytest.approx((0.0, 0.71, 0.605)) and boxes["bin_b"].size == pytest.approx(
        (0.4, 0.3, 0.3))


def test_an_inline_model_naming_a_mesh_outside_the_world_folder_is_refused(tmp_path):
    (tmp_path / "w1").mkdir()
    (tmp_path / "secret.dae").write_bytes((MODELS / "plastic_cup" / "meshes" / "plastic_cup.dae").read_bytes())
    bad = tmp_path / "w1" / "bad.world"
    bad.write_text(WORLD.read_text().replace("model://plastic_cup/meshes/plastic_cup.dae", "../secret.dae"))
    run = cli("import-world", bad, "--models", MODELS, "--out", tmp_path / "w", "--json")
    assert run.returncode == 2 and run.stdout == "" and len(run.stderr.strip().splitlines()) == 1, run.stderr
    assert "refusing a file outside" in run.stderr and str(bad) in run.stderr


def test_a_pick_list_naming_an_object_the_world_lacks_is_refused_before_anything_is_written(tmp_path):
    picks = tmp_path / "pick_list.yaml"
    picks.write_text("test_scene_num: 3\nobject_list:\n  - {name: biscuits, group: red}\n")
    run = cli("import-world", WORLD, "--models", MODELS, "--pick-list", picks, "--out", tmp_path / "w", "--json")
    assert run.returncode == 2 and run.stdout == "" and len(run.stderr.strip().splitlines()) == 1, run.stderr
    assert f"{picks}: object_list: the pick list names 'biscuits'" in run.stderr and not (tmp_path / "w").exists()
