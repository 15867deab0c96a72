"""The command line: --json, --catalogue, and one-line errors with exit 2."""
import json
import subprocess
import sys
import textwrap

import pytest
from conftest import digest

from workbook.cli import main


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "workbook", *args], capture_output=True, text=True, cwd=cwd)


def test_perceive_json_reports_every_object_and_writes_the_png(tmp_path):
    proc = run("perceive", "--world", "1", "--json", "--out", str(tmp_path), "--cloud", str(tmp_path / "w1.ply"))
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert sorted(result["visible_objects"]) == ["biscuits", "soap", "soap2"]
    assert all(n > 300 for n in result["visible_objects"].values())
    assert sorted(c["object"] for c in result["clusters"]) == ["biscuits", "soap", "soap2"]
    for c in result["clusters"]:
        # the README: purity over 99%, centroids within 5.5 mm (to its tenth of a millimetre) with the defaults
        assert c["purity"] > 0.99 and c["centroid_error_m"] < 0.00555 and len(c["centroid"]) == 3 and c["points"] > 0
    assert [s["stage"] for s in result["stages"]] == ["input", "pass_through", "ransac", "outlier", "voxel", "normals", "cluster"]
    assert result["noise_points"] > 0 and result["points"] > 10_000
    assert (tmp_path / "perceive_world1.png").stat().st_size > 10_000
    assert (tmp_path / "w1.ply").is_file()
    assert set(result["timings_ms"]) == {"build_ms", "render_ms", "cloud_ms", "perception_ms"}


def test_perceive_same_seed_same_result(tmp_path, capsys):
    outputs = []
    for _ in range(2):
        assert main(["perceive", "--world", "1", "--json", "--seed", "4", "--out", str(tmp_path)]) == 0
        result = json.loads(capsys.readouterr().out)
        result.pop("timings_ms")
        for stage in result["stages"]:
            stage.pop("ms")
        outputs.append(result)
    assert outputs[0] == outputs[1]


def test_perceive_table_output(tmp_path):
    proc = run("perceive", "--world", "2", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    for name in ("biscuits", "book", "glue", "soap", "soap2"):
        assert name in proc.stdout
    assert "5 clusters found" in proc.stdout and "wrote" in proc.stdout


@pytest.mark.parametrize("args, needle", [
    (["perceive", "--world", "7"], "unknown world '7'"),
    (["perceive", "--world", "3", "--cloud", "x.xyz"], ".pcd or .ply"),
    (["catalogue", "--catalogue", "no/such.yaml"], "no/such.yaml: file not found"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, needle):
    proc = run(*args, "--json", cwd=tmp_path)
    assert proc.returncode == 2
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and needle in errors[0], proc.stderr
    assert proc.stdout == ""
    assert not (tmp_path / "x.xyz").exists()


def test_own_catalogue_with_json(tmp_path):
    cat = tmp_path / "mine.yaml"
    cat.write_text(textwrap.dedent("""\
        objects:
          mug:
            shape: cylinder
            size: [0.08, 0.08, 0.1]
            mass: 0.2
            texture: {palette: ["#ffffff", "#000000"], pattern: bands, seed: 0}
        """))
    proc = run("catalogue", "--catalogue", str(cat), "--json")
    assert proc.returncode == 0, proc.stderr
    assert [o["name"] for o in json.loads(proc.stdout)["objects"]] == ["mug"]
    # and a world built from it through perceive
    world = tmp_path / "w.yaml"
    world.write_text("name: mugs\ntest_scene_num: 5\nobjects:\n  - {name: mug, pose: [0.6, 0.0, 0.61, 0.0]}\n")
    proc = run("perceive", "--world", str(world), "--catalogue", str(cat), "--json", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert [c["object"] for c in result["clusters"]] == ["mug"]


def test_same_seed_same_files_byte_for_byte(tmp_path):
    for run_dir in ("a", "b"):
        assert main(["perceive", "--world", "1", "--seed", "2", "--out", str(tmp_path / run_dir),
                     "--cloud", str(tmp_path / run_dir / "w1.pcd")]) == 0
    for name in ("perceive_world1.png", "w1.pcd"):
        assert digest(tmp_path / "a" / name) == digest(tmp_path / "b" / name), name
