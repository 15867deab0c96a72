"""Issue 19, Must show 1: a folder of Gazebo scan models, imported as it is
(no hand edits), goes through capture, train, recognise and `run` in worlds
1-3: 3/3, 5/5 and 8/8 recognised and 16/16 placed.

The maintainers check this with the original project's scans, which are not
in this repository. These tests make folders with the same faults
(`model_folders.scan_folders`: the eight objects' names, a DAE of about 500
faces with a 1024-pixel photographic texture, an SDF whose collision is the
mesh itself or missing, a rough underside on which a hull leans or falls
over) and take them through the same commands a user types. The whole path
(about 3 minutes on the 2-core machine) runs in full mode; quick mode checks
the import, that every object stands, and world 3's perception.

The same, by hand (README, "Your own objects"):

    python tests/model_folders.py out/scans/models
    python -m workbook import-models out/scans/models/* --out out/scans/catalogue.yaml
    python -m workbook capture --catalogue out/scans/catalogue.yaml --samples-per-object 100 --out out/scans/capture
    python -m workbook train --catalogue out/scans/catalogue.yaml --data out/scans/capture --out out/scans/model.skops
    python -m workbook recognize --world 3 --catalogue out/scans/catalogue.yaml --model out/scans/model.skops
    python -m workbook run --world all --catalogue out/scans/catalogue.yaml --model out/scans/model.skops
"""
import json
import subprocess
import sys

import pytest

from model_folders import scan_folders
from workbook import quick
from workbook.world import load_catalogue

SAMPLES = 100   # views per object: 800 in all (the default model has 4 000)


def cli(*args):
    run = subprocess.run([sys.executable, "-m", "workbook", *map(str, args), "--json"], capture_output=True, text=True,
                         timeout=1800)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout)


@pytest.fixture(scope="module")
def scans(tmp_path_factory):
    """(folder of the import, catalogue path, import-models' JSON) of the eight scan-like folders."""
    root = tmp_path_factory.mktemp("scans")
    folders = scan_folders(root / "models")
    catalogue = root / "out" / "catalogue.yaml"
    return root / "out", catalogue, cli("import-models", *folders, "--out", catalogue)


def test_scan_folders_import_as_they_are_and_every_object_stands_within_1_degree(scans):
    _, catalogue, imported = scans
    reports = {r["name"]: r for r in imported["objects"]}
    assert list(reports) == load_catalogue().names
    faces = [r["faces"] for r in reports.values()]
    assert (min(faces), max(faces)) == (336, 512) and all(r["texture"] == [512, 512] for r in reports.values())
    assert all(r["collision"].startswith(("hull", "box fitted to the mesh")) for r in reports.values())
    fitted = {n: r["hull_stability"]["tilt_degrees"] for n, r in reports.items() if "hull_stability" in r}
    print("hull tilts where a box was fitted:", fitted)
    assert sorted(fitted) == ["book", "soap2", "sticky_notes"]   # the folders have the scans' fault:
    assert fitted["book"] > 80 and min(fitted.values()) > 1.0    # one hull falls over, two lean
    assert all(r["stability"]["stands"] and r["stability"]["tilt_degrees"] < 1.0 for r in reports.values())
    checked = cli("catalogue", "--catalogue", catalogue)   # the check every command makes accepts it as it is
    assert all(o["settled"]["stands"] for o in checked["objects"])


def test_world_3_of_the_imported_scans_gives_8_clusters_of_one_object_each(scans):
    _, catalogue, _ = scans
    perceived = cli("perceive", "--world", 3, "--catalogue", catalogue)
    clusters = perceived["clusters"]
    assert len(clusters) == 8 and sorted(c["object"] for c in clusters) == sorted(load_catalogue().names)
    assert min(c["purity"] for c in clusters) > 0.99


@pytest.mark.skipif(quick(), reason="full mode only: capture, training and the main job take about 3 minutes")
def test_imported_scans_are_captured_trained_recognised_and_placed_in_worlds_1_to_3(scans):
    out, catalogue, _ = scans
    captured = cli("capture", "--catalogue", catalogue, "--samples-per-object", SAMPLES, "--out", out / "capture")
    assert captured["views"] == 8 * SAMPLES and captured["missed"] == 0
    trained = cli("train", "--catalogue", catalogue, "--data", out / "capture", "--out", out / "model.skops",
                  "--report", out / "train")
    print(f"CV {trained['cv']['mean']:.4f} +/- {trained['cv']['std']:.4f}")
    assert trained["cv"]["mean"] >= 0.99
    for world, n in ((1, 3), (2, 5), (3, 8)):
        seen = cli("recognize", "--world", world, "--catalogue", catalogue, "--model", out / "model.skops",
                   "--out", out / "recognize")
        right = sum(c["label"] == c["ground_truth"] for c in seen["clusters"])
        print(f"world {world}: {right}/{len(seen['clusters'])} recognised")
        assert len(seen["clusters"]) == n and right == n and not seen["not_found"]
    ran = cli("run", "--world", "all", "--catalogue", catalogue, "--model", out / "model.skops", "--out", out / "run")
    print("placed", ran["total"]["placed_correctly"], "of", ran["total"]["requested"])
    assert ran["total"]["requested"] == 16 and ran["total"]["placed_correctly"] == 16
    assert ran["total"]["knocked_off"] == 0
