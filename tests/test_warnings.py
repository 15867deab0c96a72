"""What went wrong reaches the user (issue 28, item 5): each of the
workbook's warnings is one line `warning: ...` on stderr and an entry of
--json's "warnings"; a model card's library versions are compared on load;
a clustering method the cloud cannot take is reported, never named in
`result.params` when it did not run."""
from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from workbook.base import DEFAULT_MODEL, WorkbookError, WorkbookWarning
from workbook.cli import main
from workbook.learning import RUNNING, card_path, load_model, novelty_path

ROOT = Path(__file__).resolve().parents[1]
NOTHING = "nothing found on the table: no clusters"


def run_cli(*argv, cwd=None):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "workbook", *map(str, argv)], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=600)


@pytest.fixture(scope="module")
def empty_world(tmp_path_factory):
    path = tmp_path_factory.mktemp("world") / "empty.yaml"
    path.write_text("name: empty\ntest_scene_num: 0\nobjects: []\n")
    return path


def warning_lines(stderr: str) -> list:
    return [line for line in stderr.splitlines() if line.startswith("warning: ")]


# --- the CLI says each warning once, on stderr and in the JSON --------------------------------

def test_perceive_on_an_empty_table_prints_the_warning_line(empty_world, tmp_path):
    proc = run_cli("perceive", "--world", empty_world, "--out", tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert warning_lines(proc.stderr) == [f"warning: {NOTHING}"]
    assert "0 clusters found" in proc.stdout


def test_perceive_json_on_an_empty_table_lists_the_warning(empty_world, tmp_path):
    proc = run_cli("perceive", "--world", empty_world, "--out", tmp_path, "--json")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)   # stdout holds the JSON alone
    assert result["warnings"] == [NOTHING] and result["clusters"] == []
    assert warning_lines(proc.stderr) == [f"warning: {NOTHING}"]


def test_each_workbook_warning_is_one_line_once_and_library_warnings_only_with_debug(monkeypatch, capfd):

    def warns(args):
        for _ in range(3):
            warnings.warn(WorkbookWarning("first\nsecond"))   # said three times, from one place
        warnings.warn("a library's deprecation", DeprecationWarning)
        warnings.warn(WorkbookWarning("another"))
        return {"ok": 1}
    monkeypatch.setattr("workbook.cli._catalogue.cmd_catalogue", warns)
    capfd.readouterr()
    assert main(["catalogue", "--json"]) == 0
    out, err = capfd.readouterr()
    assert json.loads(out) == {"ok": 1, "warnings": ["first\\nsecond", "another"]}
    assert err.splitlines() == ["warning: first\\nsecond", "warning: another"]
    assert main(["catalogue", "--json", "--debug"]) == 0
    out, err = capfd.readouterr()
    assert json.loads(out)["warnings"] == ["first\\nsecond", "another"]
    assert "a library's deprecation" in err and warning_lines(err) == ["warning: first\\nsecond", "warning: another"]


def test_no_warnings_no_warnings_key(monkeypatch, capfd):
    monkeypatch.setattr("workbook.cli._catalogue.cmd_catalogue", lambda args: {"ok": 1})
    capfd.readouterr()
    assert main(["catalogue", "--json"]) == 0
    out, err = capfd.readouterr()
    assert json.loads(out) == {"ok": 1} and err == ""


def test_a_warning_before_an_error_is_still_said(monkeypatch, capfd):

    def fails(args):
        warnings.warn(WorkbookWarning("on the way"))
        raise WorkbookError("bad input", field="x")
    monkeypatch.setattr("workbook.cli._catalogue.cmd_catalogue", fails)
    capfd.readouterr()
    assert main(["catalogue", "--json"]) == 2
    out, err = capfd.readouterr()
    assert out == "" and err.splitlines() == ["warning: on the way", "error: x: bad input"]


# --- the model card's library versions --------------------------------------------------------

def model_with_versions(folder: Path, **versions) -> Path:
    """The default model's three files copied into `folder`, its card's versions changed (None: removed)."""
    model = folder / "m.skops"
    shutil.copy(DEFAULT_MODEL, model)
    shutil.copy(novelty_path(DEFAULT_MODEL), novelty_path(model))
    card = json.loads(card_path(DEFAULT_MODEL).read_text())
    card["novelty"]["file"] = novelty_path(model).name
    card["versions"] = {**card["versions"], **{k.replace("_", "-"): v for k, v in versions.items()}}
    card["versions"] = {k: v for k, v in card["versions"].items() if v is not None}
    card_path(model).write_text(json.dumps(card))
    return model


def bump(version: str, part: int, by: int = 1) -> str:
    """`version` (major.minor.patch) with its `part` (0, 1, 2) moved by `by`, the later parts 0."""
    numbers = [int(v) for v in version.split(".")[:3]]
    numbers[part] += by
    return ".".join(str(n) for n in numbers[:part + 1] + [0] * (2 - part))


def test_the_default_models_card_matches_the_running_libraries():
    """The committed model was trained under the pinned versions: it loads without a warning."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", WorkbookWarning)
        load_model(DEFAULT_MODEL)


def test_a_card_from_another_scikit_learn_minor_version_gets_its_line(tmp_path):
    model = model_with_versions(tmp_path, scikit_learn=bump(RUNNING["scikit-learn"], 1, -1 if
                                                            int(RUNNING["scikit-learn"].split(".")[1]) else 1))
    proc = run_cli("recognize", "--world", "1", "--model", model, "--out", tmp_path)
    assert proc.returncode == 2
    assert len(proc.stderr.splitlines()) == 1, proc.stderr
    line = proc.stderr.strip()
    assert line.startswith(f"error: {card_path(model)}: versions.scikit-learn: the model was trained under "
                           "scikit-learn ")
    assert f"this is {RUNNING['scikit-learn']}" in line and f"`python -m workbook train --out {model}`" in line


@pytest.mark.parametrize("library", ["scikit-learn", "skops", "numpy"])
def test_another_major_version_is_refused(tmp_path, library):
    model = model_with_versions(tmp_path, **{library.replace("-", "_"): bump(RUNNING[library], 0)})
    with pytest.raises(WorkbookError, match=rf"versions\.{library}: .*another major or minor version.*train"):
        load_model(model)


def test_another_skops_minor_version_is_refused(tmp_path):
    model = model_with_versions(tmp_path, skops=bump(RUNNING["skops"], 1))
    with pytest.raises(WorkbookError, match=r"versions\.skops"):
        load_model(model)


def test_another_numpy_minor_version_is_known_compatible_and_loads_with_a_warning(tmp_path):
    model = model_with_versions(tmp_path, numpy=bump(RUNNING["numpy"], 1))
    with pytest.warns(WorkbookWarning, match=r"trained under numpy .* loaded, as the model's arrays are stored as .npy"):
        classifier = load_model(model)
    assert classifier.classes == load_model(DEFAULT_MODEL).classes


def test_another_patch_release_loads_with_a_warning(tmp_path):
    model = model_with_versions(tmp_path, scikit_learn=bump(RUNNING["scikit-learn"], 2))
    with pytest.warns(WorkbookWarning, match=r"scikit-learn .* \(another patch release; loaded\)"):
        load_model(model)


@pytest.mark.parametrize("versions, field", [
    ({"scikit_learn": None}, "versions.scikit-learn"),
    ({"numpy": 2}, "versions.numpy"),
    ({"skops": "not a version"}, "versions.skops"),
])
def test_a_card_without_a_readable_version_is_refused(tmp_path, versions, field):
    model = model_with_versions(tmp_path, **versions)
    with pytest.raises(WorkbookError, match=rf"{field}: .*retrain"):
        load_model(model)


def test_a_card_with_no_versions_at_all_is_refused(tmp_path):
    model = model_with_versions(tmp_path)
    card = json.loads(card_path(model).read_text())
    card.pop("versions")
    card_path(model).write_text(json.dumps(card))
    with pytest.raises(WorkbookError, match=r"versions: missing"):
        load_model(model)


# --- a clustering method the cloud cannot take -------------------------------------------------

def perceive_quietly(cloud, method):
    from workbook.perception import PerceptionParams, perceive
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = perceive(cloud, PerceptionParams(cluster_method=method))
    return result, [str(w.message) for w in caught if issubclass(w.category, WorkbookWarning)]


def test_a_method_that_runs_is_the_one_params_names(world3):
    _, _, cloud = world3
    for method in ("segment", "grid", "euclidean", "dbscan"):
        result, said = perceive_quietly(cloud, method)
        assert result.params.cluster_method == method and result.asked_method is None and said == []


def test_grid_clustering_on_a_cloud_off_the_image_grid_is_reported_and_warned(world3):
    _, _, cloud = world3
    scattered = dataclasses.replace(cloud, image_shape=None)
    result, said = perceive_quietly(scattered, "grid")
    assert result.params.cluster_method == "euclidean" and result.asked_method == "grid"
    assert len(said) == 1 and "'grid' needs an organised cloud" in said[0]
    euclidean, _ = perceive_quietly(scattered, "euclidean")
    assert [len(c) for c in result.clusters] == [len(c) for c in euclidean.clusters]   # what ran is what it says


def test_segment_on_a_cloud_with_no_viewpoint_is_reported_as_what_ran(world3):
    _, _, cloud = world3
    on_grid, said = perceive_quietly(dataclasses.replace(cloud, viewpoint=None), "segment")
    assert on_grid.params.cluster_method == "grid" and on_grid.asked_method == "segment" and said == []
    off_grid, said = perceive_quietly(dataclasses.replace(cloud, viewpoint=None, image_shape=None), "segment")
    assert off_grid.params.cluster_method == "euclidean" and off_grid.asked_method == "segment" and said == []
    kdtree, _ = perceive_quietly(dataclasses.replace(cloud, image_shape=None), "segment")
    assert kdtree.params.cluster_method == "segment" and kdtree.asked_method is None   # the comparator's k-d tree form
