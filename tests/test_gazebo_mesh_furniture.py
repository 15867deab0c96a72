"""Issue 30: a saved Gazebo world draws and collides its furniture with one mesh each (the original exercise's
table and drop boxes are `model://short_table/meshes/short_table.dae` and `model://dropbox/meshes/dropbox.dae`,
static, inline). import-world reads a static mesh with a flat top at a height the PR2 reaches as a table, a
static mesh open at the top as a drop box, and places no other static model as an object."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

DATA = Path(__file__).parent / "data"
REAL = DATA / "real_models"

MODEL_SDF = """<?xml version="1.0"?>
<sdf version="1.6"><model name="{name}"><static>true</static><link name="link_0">
<visual name="visual"><geometry><mesh><uri>model://{name}/meshes/{name}.dae</uri></mesh></geometry></visual>
<collision name="collision"><geometry><mesh><uri>model://{name}/meshes/{name}.dae</uri></mesh></geometry></collision>
</link></model></sdf>
"""


def boxes_mesh(parts) -> trimesh.Trimesh:
    """One mesh of boxes, each (size (3,), centre (3,)) metres."""
    return trimesh.util.concatenate([trimesh.creation.box(extents=size, transform=trimesh.transformations
                                                          .translation_matrix(centre)) for size, centre in parts])


def furniture_folder(root: Path, name: str, mesh: trimesh.Trimesh):
    """A Gazebo model folder `root/name` whose one link is drawn and collides as `mesh` (a DAE), static."""
    (root / name / "meshes").mkdir(parents=True)
    (root / name / "meshes" / f"{name}.dae").write_bytes(trimesh.exchange.dae.export_collada(mesh))
    (root / name / "model.sdf").write_text(MODEL_SDF.format(name=name))
    (root / name / "model.config").write_text(f"<?xml version='1.0'?><model><name>{name}</name>"
                                              "<sdf version='1.6'>model.sdf</sdf></model>")


def inline(name: str, folder: str, pose: str) -> str:
    """A static model written out inline, as Gazebo saves a world: its mesh named by model:// URI."""
    uri = f"model://{folder}/meshes/{folder}.dae"
    return (f"<model name='{name}'><static>1</static><link name='link_0'><visual name='visual'><geometry><mesh>"
            f"<uri>{uri}</uri></mesh></geometry></visual><collision name='collision'><geometry><mesh><uri>{uri}"
            f"</uri></mesh></geometry></collision></link><pose frame=''>{pose}</pose></model>")


@pytest.fixture
def world(tmp_path) -> Path:
    """A world like the original's: a mesh table (top 0.8 x 1.0 m at 0.61 m), two mesh drop boxes (0.4 x
    0.3 x 0.3 m, open at 0.605 m) each side of the robot, a static coke can, a coke can and a wood cube."""
    models = tmp_path / "models"
    legs = [((0.05, 0.05, 0.58), (sx * 0.35, sy * 0.45, 0.29)) for sx in (-1, 1) for sy in (-1, 1)]
    furniture_folder(models, "short_table", boxes_mesh([((0.8, 1.0, 0.03), (0.0, 0.0, 0.595)), *legs]))
    panels = [((0.4, 0.3, 0.01), (0, 0, 0.005)), ((0.01, 0.3, 0.3), (0.195, 0, 0.15)),
              ((0.01, 0.3, 0.3), (-0.195, 0, 0.15)), ((0.4, 0.01, 0.3), (0, 0.145, 0.15)),
              ((0.4, 0.01, 0.3), (0, -0.145, 0.15))]
    furniture_folder(models, "dropbox", boxes_mesh(panels))
    path = tmp_path / "saved.world"
    path.write_text(
        "<sdf version='1.6'><world name='default'>"
        + inline("short_table", "short_table", "0.6 0 0 0 0 0")
        + inline("dropbox", "dropbox", "9 9 0 0 0 0") + inline("dropbox_clone", "dropbox", "0 0.71 0.305 0 0 0")
        + "<include><uri>model://coke_can</uri><name>decor</name><static>true</static>"
          "<pose>0.75 0.3 0.61 0 0 0</pose></include>"
        + "<include><uri>model://coke_can</uri><pose>0.55 -0.2 0.61 0 0 0</pose></include>"
        + "<include><uri>model://wood_cube_5cm</uri><pose>0.6 0.1 0.61 0 0 0</pose></include>"
        + "<state world_name='default'><model name='dropbox'><pose frame=''>0 -0.71 0.305 0 0 0</pose></model>"
          "</state></world></sdf>")
    return path


def import_world(world: Path, *more) -> dict:
    run = subprocess.run([sys.executable, "-m", "workbook", "import-world", world, "--models", world.parent / "models",
                          REAL, "--out", world.parent / "out", "--json", *map(str, more)],
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout)


def test_a_mesh_table_and_mesh_drop_boxes_are_furniture_and_a_static_model_is_not_placed(world):
    result = import_world(world)
    assert result["tables"] == {"main": {"centre": [0.6, 0.0], "size": [0.8, 1.0], "height": 0.61, "yaw": 0.0}}
    assert sorted(p["name"] for p in result["placed"]) == ["coke_can", "wood_cube_5cm"]
    assert result["boxes"] == ["dropbox_clone", "dropbox"]                  # left (y > 0), then right
    boxes = {b["name"]: b for b in __import__("yaml").safe_load((world.parent / "out" / "world.yaml").read_text())
             ["boxes"]}
    assert boxes["dropbox"]["position"] == pytest.approx([0.0, -0.71, 0.605])      # the <state> block's pose
    assert boxes["dropbox"]["arm"] == "right" and boxes["dropbox_clone"]["group"] == "red"
    assert np.allclose(boxes["dropbox_clone"]["size"], [0.4, 0.3, 0.3])
    assert any(line.startswith("decor: static") for line in result["not_used"])


def test_with_a_dropbox_yaml_the_mesh_boxes_are_listed_as_not_used(world):
    result = import_world(world, "--dropbox", DATA / "gazebo_world" / "dropbox.yaml")
    assert result["boxes"] == ["left", "right"]
    not_used = " | ".join(result["not_used"])
    assert "dropbox: an open container; dropbox.yaml gives the drop boxes" in not_used
    assert "dropbox_clone: an open container" in not_used
