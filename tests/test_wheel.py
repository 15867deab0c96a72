"""The package finds its built-in data and model both in a checkout and
installed, and the wheel's configuration carries every file of data/ and
models/. (The wheel itself is built, installed into a fresh environment and
run from an empty folder by .ci/wheel-check, `make test-wheel`.)"""
import fnmatch
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from workbook.base import DEFAULT_CATALOGUE, DEFAULT_MODEL, resource_dir

ROOT = Path(__file__).resolve().parent.parent
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_a_checkout_finds_data_and_models_beside_the_package():
    assert resource_dir("data") == ROOT / "data" and resource_dir("models") == ROOT / "models"
    assert DEFAULT_CATALOGUE == ROOT / "data" / "catalogue.yaml" and DEFAULT_MODEL == ROOT / "models" / "default.skops"
    with pytest.raises(ValueError, match="expected one of"):
        resource_dir("notebooks")


def test_the_wheel_maps_every_file_of_data_and_models_into_the_package():
    setuptools = PYPROJECT["tool"]["setuptools"]
    mapped = setuptools["package-dir"]
    assert mapped == {"workbook.data": "data", "workbook.models": "models"}
    for top in ("data", "models"):
        for path in sorted((ROOT / top).rglob("*")):
            if not path.is_file() or "__pycache__" in path.parts:
                continue
            rel = path.relative_to(ROOT / top)
            package = ".".join([f"workbook.{top}", *rel.parts[:-1]])
            assert package in setuptools["packages"], f"{path}: its folder is not a package of the wheel"
            patterns = setuptools["package-data"].get(package, [])
            assert any(fnmatch.fnmatch(rel.name, p) for p in patterns), f"{path} is not in the wheel's package data"


def test_the_licence_is_an_spdx_string_with_its_file():
    project = PYPROJECT["project"]
    assert project["license"] == "MIT" and project["license-files"] == ["LICENSE"]
    assert "MIT License" in (ROOT / "LICENSE").read_text()
    assert any(r.startswith("setuptools>=77") for r in PYPROJECT["build-system"]["requires"])


def test_an_installed_layout_finds_its_data_inside_the_package(tmp_path):
    # The wheel's layout: site/workbook/ with data/ and models/ inside it, and no checkout around.
    site = tmp_path / "site"
    shutil.copytree(ROOT / "workbook", site / "workbook", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "data", site / "workbook" / "data")
    shutil.copytree(ROOT / "models", site / "workbook" / "models")
    empty = tmp_path / "empty"
    empty.mkdir()
    code = ("import workbook; from workbook.base import DEFAULT_CATALOGUE, DEFAULT_MODEL; from workbook.world import load_catalogue; "
            "from workbook.learning import load_model; from workbook.world import load_world; "
            "load_model(DEFAULT_MODEL); print(len(load_catalogue()), len(load_world(3).objects)); "
            "print(workbook.__file__); print(DEFAULT_CATALOGUE); print(DEFAULT_MODEL)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=empty,
                          env={"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin", "MPLBACKEND": "Agg"})
    assert proc.returncode == 0, proc.stderr
    counts, init, catalogue, model = proc.stdout.split("\n")[:4]
    assert counts == "8 8"
    assert Path(init) == site / "workbook" / "__init__.py"
    assert Path(catalogue) == site / "workbook" / "data" / "catalogue.yaml"
    assert Path(model) == site / "workbook" / "models" / "default.skops"
    assert list(empty.iterdir()) == []
