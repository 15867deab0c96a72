"""Issue 30, Must show 1: the eight Gazebo database objects that are not furniture (tests/data/real_models, as
they are) import and stand, the report says which fit the PR2's open gripper, all eight are captured and
trained on (cross-validated accuracy printed) and recognised on a table, and those that fit are picked and
placed; a request for one that does not fit is reported as too wide, not faked."""
from pathlib import Path

import pytest
from workbook_cli import cli, ok_json

DATA = Path(__file__).parent / "data"
MODELS = DATA / "real_models"
FOLDERS = ["beer", "bowl", "coke_can", "cordless_drill", "cricket_ball", "hammer", "plastic_cup", "wood_cube_5cm"]
FIT = {"coke_can": 6.7, "cricket_ball": 7.5, "plastic_cup": 7.3, "wood_cube_5cm": 5.0}   # cm at the narrowest
TOO_WIDE = {"beer": 11.0, "bowl": 19.6, "drill": 18.5, "hammer": 13.0}
SAMPLES = 20   # views per object; the same in quick and full mode, so that both runs pick with the same model


@pytest.fixture(scope="module")
def imported(tmp_path_factory) -> tuple:
    """(the catalogue of the eight folders imported as they are, the import's JSON report)."""
    catalogue = tmp_path_factory.mktemp("database") / "catalogue.yaml"
    return catalogue, ok_json(cli("import-models", *(MODELS / f for f in FOLDERS), "--out", catalogue, "--json"))


def test_the_report_says_which_objects_fit_the_gripper_measured_on_what_they_collide_as(imported, tmp_path):
    catalogue, result = imported
    grip = {r["name"]: r["gripper"] for r in result["objects"]}
    assert sorted(grip) == sorted([*FIT, *TOO_WIDE])
    assert all(r["stability"]["stands"] for r in result["objects"])
    assert {n for n, g in grip.items() if g["fits"]} == set(FIT)
    for name, cm in {**FIT, **TOO_WIDE}.items():
        assert 100 * grip[name]["narrowest_m"] == pytest.approx(cm, abs=0.06), name
    assert grip["beer"]["collides_as"] == "its cylinder"                 # the SDF's own radius, 0.055 m
    assert grip["bowl"]["collides_as"] == "its cylinder collision"       # the SDF's: solid, 19.6 cm across
    assert grip["drill"]["collides_as"] == grip["hammer"]["collides_as"] == "its box collision"
    hammer = next(r for r in result["objects"] if r["name"] == "hammer")   # <static>true</static> in its SDF
    assert any(line.startswith("static: the SDF holds it fixed") for line in hammer["adjustments"])
    text = cli("import-models", *(MODELS / f for f in FOLDERS), "--out", tmp_path / "catalogue.yaml")
    assert text.returncode == 0, text.stderr
    said = [line.strip() for line in text.stdout.splitlines() if "for the gripper" in line]
    assert len(said) == 4 and "too wide for the gripper: 11.0 cm > 9.5 cm at its narrowest (its cylinder)" in said[0]


def test_all_eight_are_trained_on_and_recognised_and_those_that_fit_are_placed(imported, tmp_path):
    catalogue, _ = imported
    captured = ok_json(cli("capture", "--catalogue", catalogue, "--samples-per-object", SAMPLES, "--workers", 1,
                           "--out", tmp_path / "cap", "--json"))
    assert captured["missed"] == 0
    trained = ok_json(cli("train", "--catalogue", catalogue, "--data", tmp_path / "cap", "--out",
                          tmp_path / "m.skops", "--report", tmp_path / "train", "--json"))
    cv = trained["cv"]
    print(f"CV {cv['mean']:.4f} +/- {cv['std']:.4f} ({SAMPLES} views per object)")   # 0.9625 +/- 0.036 when written
    assert cv["mean"] >= 0.9 and sorted(trained["classes"]) == sorted([*FIT, *TOO_WIDE])
    ran = ok_json(cli("run", "--world", DATA / "gazebo_world" / "database_objects.yaml", "--catalogue", catalogue,
                      "--model", tmp_path / "m.skops", "--pick-list",
                      DATA / "gazebo_world" / "database_objects_pick_list.yaml", "--out", tmp_path / "run", "--json"))
    world = ran["worlds"][0]
    assert world["recognised"] == sorted([*FIT, *TOO_WIDE])             # every one of the eight on the table
    rows = {r["object"]: r for r in world["rows"]}
    assert sorted(rows) == sorted([*FIT, "beer"]) and all(r["label_correct"] for r in rows.values())
    assert sorted(n for n, r in rows.items() if r["placed"]) == sorted(FIT)
    assert rows["beer"]["failure"] == "too wide to grasp" and ran["total"]["knocked_off"] == 0


def test_the_narrowest_width_is_the_least_span_over_every_direction_whatever_the_turn():
    import numpy as np

    from workbook.jobs import narrowest_width
    rng = np.random.default_rng(0)
    for turn in (0.0, 0.5, 1.2):
        c, s = np.cos(turn), np.sin(turn)
        rectangle = rng.uniform(-0.5, 0.5, (400, 2)) * [0.3, 0.08]
        rectangle = np.vstack([rectangle, [[0.15, 0.04], [-0.15, -0.04], [0.15, -0.04], [-0.15, 0.04]]])
        assert narrowest_width(rectangle @ [[c, s], [-s, c]]) == pytest.approx(0.08, abs=1e-9)
    angles = np.linspace(0.0, 2 * np.pi, 720, endpoint=False)
    disc = 0.055 * np.column_stack([np.cos(angles), np.sin(angles)])
    assert narrowest_width(disc) == pytest.approx(0.11, abs=1e-4)                 # the beer's diameter
    triangle = np.array([[0.0, 0.0], [0.2, 0.0], [0.1, 0.1 * np.sqrt(3)]])        # equilateral: its height
    assert narrowest_width(triangle) == pytest.approx(0.1 * np.sqrt(3), abs=1e-9)
