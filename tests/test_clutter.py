"""Random clutter: seeded scenes, visible fractions, accuracy by visibility."""
import json
import subprocess
import sys

import numpy as np
import pytest

from workbook.cli import CLUTTER_FAMILIES
from workbook.jobs import (CLEARANCE, CLOSE_GAPS, FAMILIES, accuracy_by_visibility, clutter_scene,
    pick_pose_accuracy, run_clutter)
from workbook.base import WorkbookError


def test_a_scene_is_the_same_for_the_same_seed_and_holds_3_to_8_objects():
    a, b = clutter_scene(4, seed=7), clutter_scene(4, seed=7)
    assert a == b
    assert 3 <= len(a) <= 8 and len({r["object"] for r in a}) == len(a)
    assert all(0.0 <= r["visible"] <= 1.0 for r in a)
    assert clutter_scene(5, seed=7) != a


def test_accuracy_by_visibility_bins_the_records():
    records = [{"visible": v, "correct": c} for v, c in ((0.1, False), (0.3, True), (0.6, True), (0.9, True),
                                                          (0.95, False), (1.0, True))]
    rows = accuracy_by_visibility(records)
    assert [r["objects"] for r in rows] == [1, 1, 1, 3, 4]
    assert rows[-1]["summary"] and rows[-1]["accuracy"] == 0.75


def test_the_spread_series_0_labels_268_of_its_273_well_visible_objects_not_worse_than_the_96_percent_before():
    scenes = 50  # the README's series 0; about 10 s on two cores, so quick mode runs it too
    records = run_clutter(scenes, seed=0)
    well_visible = accuracy_by_visibility(records)[-1]
    assert well_visible["summary"] and well_visible["from"] == 0.5   # at least half visible
    # 262 of 273 (96.0%) with Euclidean clustering; 265 (97.1%) with the edge-aware segmentation (s16);
    # 268 (98.2%) with its seam test (Comparator.seams)
    assert (well_visible["correct"], well_visible["objects"]) == (268, 273), well_visible
    assert well_visible["accuracy"] >= 0.960
    assert any(r["visible"] < 0.9 for r in records)  # some objects are hidden in part
    pick = pick_pose_accuracy(records)
    assert (pick["within"], pick["objects"]) == (264, 268)


def test_the_close_family_labels_95_percent_of_its_well_visible_objects_with_their_pick_pose_within_2_cm():
    # Issue 16's figure, all 50 scenes of the close family (`clutter --scenes 50 --family close`; about
    # 40 s on two cores). Euclidean clustering labelled 74.0% right, the edge-aware segmentation 92.1%
    # (its misses: pairs 0.2-3.3 mm apart, one segment); with its seam test 261 of 265 (98.5%).
    records = run_clutter(50, seed=0, family="close")
    well_visible = accuracy_by_visibility(records)[-1]
    assert (well_visible["correct"], well_visible["objects"]) == (261, 265), well_visible
    assert well_visible["accuracy"] >= 0.95
    pick = pick_pose_accuracy(records)
    assert (pick["within"], pick["objects"]) == (256, 261)
    assert pick["share"] >= 0.95


def test_clutter_cli(tmp_path):
    png = tmp_path / "c.png"
    proc = subprocess.run([sys.executable, "-m", "workbook", "clutter", "--scenes", "3", "--seed", "1", "--json",
                           "--png", str(png)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["scenes"] == 3 and len(out["rows"]) == 5 and png.stat().st_size > 5000
    with pytest.raises(WorkbookError, match="scenes"):
        run_clutter(0)


def test_the_close_family_keeps_every_object_0_to_1_5_cm_from_its_nearest_neighbour():
    # measured on the built, settled scenes by PyBullet's closest points (clutter.nearest_gaps); settling
    # moves an object by at most a millimetre here, which the bounds allow
    records = [r for i in range(8) for r in clutter_scene(i, seed=0, family="close")]
    gaps = [r["gap"] for r in records]
    assert len(records) >= 8 * 3 and all(r["family"] == "close" for r in records)
    assert all(-0.001 <= g <= CLOSE_GAPS[1] + 0.001 for g in gaps), gaps
    assert min(gaps) < 0.001                      # touching included
    assert sum(g < 0.01 for g in gaps) > len(gaps) / 2 > sum(g > 0.01 for g in gaps) > 0   # spread over the range
    # the spread family, placed CLEARANCE apart (an object that topples while settling may end nearer)
    spread = [r["gap"] for i in range(3) for r in clutter_scene(i, seed=0)]
    assert float(np.median(spread)) >= CLEARANCE > CLOSE_GAPS[1]


def test_clutter_refuses_an_unknown_family_and_the_cli_reports_the_family(tmp_path):
    with pytest.raises(WorkbookError, match="family"):
        run_clutter(1, family="piled")
    proc = subprocess.run([sys.executable, "-m", "workbook", "clutter", "--scenes", "2", "--family", "close",
                           "--json", "--png", str(tmp_path / "c.png")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["family"] == "close" and {r["family"] for r in out["records"]} == {"close"}
    assert all(r["gap"] <= CLOSE_GAPS[1] + 0.001 for r in out["records"])
    proc = subprocess.run([sys.executable, "-m", "workbook", "run", "--family", "close", "--json"],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "--family" in proc.stderr and proc.stdout == ""


def test_the_command_lines_families_are_the_clutter_series_families():
    assert CLUTTER_FAMILIES == FAMILIES == ("spread", "close")
