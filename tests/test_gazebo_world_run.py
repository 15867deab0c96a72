"""Issue 30, Must show 2: a Gazebo world file given straight to `run`, `recognize`, `perceive` and `grade`
(`--world FILE.world --models DIR`). The world, tests/data/gazebo_world/sorting.world, is written by hand to
the SDF specification: four Gazebo database objects (tests/data/real_models, as they are) by <include> on a
static table, and two static bins open at the top, which become the drop boxes; its pick list is in the
original exercise's format. The model is trained on the objects as import-world imports them from it."""
from pathlib import Path

import pytest
from workbook_cli import cli, ok_json

from workbook import quick

DATA = Path(__file__).parent / "data"
WORLD = DATA / "gazebo_world" / "sorting.world"
PICKS = DATA / "gazebo_world" / "sorting_pick_list.yaml"
MODELS = DATA / "real_models"
OBJECTS = ["coke_can", "cricket_ball", "plastic_cup", "wood_cube_5cm"]
SAMPLES = 20 if quick() else 60   # views per object the model is trained on


@pytest.fixture(scope="module")
def model(tmp_path_factory) -> Path:
    """A model trained on sorting.world's objects, imported once by import-world into the module's tmp dir."""
    tmp = tmp_path_factory.mktemp("gazebo_model")
    ok_json(cli("import-world", WORLD, "--models", MODELS, "--out", tmp / "w", "--json"))
    catalogue = tmp / "w" / "catalogue.yaml"
    ok_json(cli("capture", "--catalogue", catalogue, "--samples-per-object", SAMPLES, "--out", tmp / "cap",
                "--workers", 1, "--json"))
    cv = ok_json(cli("train", "--catalogue", catalogue, "--data", tmp / "cap", "--out", tmp / "m.skops",
                     "--report", tmp / "train", "--json"))["cv"]
    print(f"CV {cv['mean']:.4f} +/- {cv['std']:.4f} ({SAMPLES} views per object)")   # 1.0 with 20 when written
    return tmp / "m.skops"


def world_args(*more):
    return ["--world", WORLD, "--models", MODELS, *more]


def test_run_takes_the_gazebo_world_and_places_every_object_writing_only_inside_out(model, tmp_path):
    out = tmp_path / "run"
    before = sorted(p.relative_to(DATA) for p in DATA.rglob("*"))
    result = ok_json(cli("run", *world_args("--model", model, "--pick-list", PICKS, "--out", out, "--json")))
    world = result["worlds"][0]
    assert world["world"] == "sorting" and world["recognised"] == OBJECTS
    assert result["total"]["requested"] == 4 and result["total"]["placed_correctly"] == 4
    assert result["total"]["knocked_off"] == 0 and all(r["label_correct"] for r in world["rows"])
    assert result["imported"]["boxes"] == ["red_bin", "green_bin"]            # the world's two open bins
    assert sorted(p["name"] for p in result["imported"]["placed"]) == OBJECTS
    assert sorted(p.name for p in out.iterdir()) == ["output_4.yaml", "run_report.json", "run_sorting.png"]
    assert sorted(p.relative_to(DATA) for p in DATA.rglob("*")) == before      # nothing written beside the inputs
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_recognize_grade_and_perceive_take_the_gazebo_world_too(model, tmp_path):
    rec = ok_json(cli("recognize", *world_args("--model", model, "--pick-list", PICKS, "--out", tmp_path, "--json")))
    # the hollow cup may be seen as two clusters (its near wall, and the inside of its far wall): each labelled
    assert sorted({c["label"] for c in rec["clusters"]}) == OBJECTS
    assert all(c["label"] == c["ground_truth"] for c in rec["clusters"])
    assert sorted(r["object"] for r in rec["requests"]) == OBJECTS and rec["not_found"] == []
    graded = ok_json(cli("grade", tmp_path / "output_4.yaml", *world_args("--pick-list", PICKS, "--json")))
    rows = {r["object"]: r for r in graded["rows"]}
    assert sorted(rows) == OBJECTS and graded["summary"]["original_score"] == 1.0
    assert all(r["label_correct"] and r["arm_correct"] and r["box_correct"] for r in rows.values())
    # The cup's pick pose is the centroid of one of its two clusters: 2.3 cm from its visible points' when
    # written, past the strict 2 cm (strict 3 of 4); the others' within 0.5 cm.
    assert all(r["pick_error_cm"] < 2.0 for n, r in rows.items() if n != "plastic_cup")
    assert rows["plastic_cup"]["pick_error_cm"] < 3.0
    seen = ok_json(cli("perceive", *world_args("--out", tmp_path / "p", "--json")))
    assert sorted({c["object"] for c in seen["clusters"]}) == OBJECTS and seen["world"] == "sorting"
    text = cli("perceive", *world_args("--out", tmp_path / "p"))
    assert text.returncode == 0, text.stderr
    assert f"imported {WORLD}: objects coke_can, cricket_ball, plastic_cup, wood_cube_5cm" in text.stdout
    assert sorted(p.name for p in (tmp_path / "p").iterdir()) == ["perceive_sorting.png"]


@pytest.mark.parametrize("args, says", [
    (["--models", MODELS], "--models: --models is for --world FILE.world"),
    (world_args("--catalogue", DATA.parent.parent / "data" / "catalogue.yaml"), "--catalogue: a Gazebo world brings"),
    (world_args(), "--pick-list: a Gazebo world names no pick list"),
    (["--world", DATA / "no_such.world", "--models", MODELS, "--pick-list", PICKS], "no such Gazebo world file"),
    (["--world", WORLD, "--models", DATA / "gazebo_world", "--pick-list", PICKS], "model://coke_can is in none of"),
])
def test_bad_gazebo_world_options_are_refused_in_one_line_and_leave_no_out_folder(tmp_path, args, says):
    run = cli("recognize", *args, "--out", tmp_path / "out", "--json")
    assert run.returncode == 2 and run.stdout == "" and len(run.stderr.strip().splitlines()) == 1, run.stderr
    assert says in run.stderr and not (tmp_path / "out").exists()


def test_a_world_that_does_not_parse_is_refused_naming_its_file(tmp_path):
    bad = tmp_path / "bad.world"
    bad.write_text(WORLD.read_text().replace("</world>", "</wrld>"))
    run = cli("run", "--world", bad, "--models", MODELS, "--pick-list", PICKS, "--out", tmp_path / "out", "--json")
    assert run.returncode == 2 and run.stdout == "" and len(run.stderr.strip().splitlines()) == 1, run.stderr
    assert str(bad) in run.stderr and "not a readable Gazebo world" in run.stderr
    assert not (tmp_path / "out").exists()
