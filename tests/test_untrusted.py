"""Every file the workbook reads is untrusted (issue 14).

A model file must never run code, and every bad input gets one line on
stderr naming the file (and the line and field where there is one), exit
status 2, no traceback, and nothing written, in --out or anywhere else.

Most cases run in-process through `cli.main` (with capfd, which sees what C
libraries print too); a representative set runs as subprocesses with a
timeout (the code-running model through every --model command, a FIFO, a
../ world name, Ctrl-C and a killed capture).
"""
import json
import os
import re
import shutil
import signal
import stat
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml

from workbook.world import DATA_DIR
from workbook.base import DEFAULT_CATALOGUE, DEFAULT_MODEL, WorkbookError, load_yaml
from workbook.learning import card_path, model_binding, novelty_path, load_model
from workbook.cli import build_parser, main

ROOT = DATA_DIR.parent
TIMEOUT = 240   # seconds a subprocess may take before the test calls it a hang


# --- helpers -------------------------------------------------------------------------------

def files_under(folder: Path) -> list:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*")) if folder.exists() else []


def assert_refused(rc, out, err, needles=(), *, out_dir=None):
    """Exit 2, stdout empty, exactly one line on stderr, starting "error: "
    and holding every needle (the file, the field, the line), no traceback,
    and nothing written in `out_dir`."""
    lines = err.splitlines()
    assert rc == 2, (rc, err)
    assert out == "", out
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err
    for needle in needles:
        assert str(needle) in lines[0], (needle, lines[0])
    if out_dir is not None:
        assert files_under(Path(out_dir)) == [], files_under(Path(out_dir))


def run_main(capfd, *argv):
    """main(argv) in-process with --json: (status, stdout, stderr), C-level output included."""
    capfd.readouterr()
    rc = main([*map(str, argv), "--json"])
    captured = capfd.readouterr()
    return rc, captured.out, captured.err


def run_cli(*argv, cwd=None, timeout=TIMEOUT):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-m", "workbook", *map(str, argv), "--json"], capture_output=True,
                          text=True, cwd=cwd, timeout=timeout, env=env)
    return proc.returncode, proc.stdout, proc.stderr


def copy_default_model(folder: Path, name: str = "m") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    model = folder / f"{name}.skops"
    shutil.copy(DEFAULT_MODEL, model)
    card = json.loads(card_path(DEFAULT_MODEL).read_text())
    shutil.copy(novelty_path(DEFAULT_MODEL), novelty_path(model))
    card["novelty"]["file"] = novelty_path(model).name
    card_path(model).write_text(json.dumps(card))
    return model


def write_card(model: Path, card: dict, rebind: bool = True):
    if rebind and isinstance(card.get("classes"), list):
        card = {**card, "binding": model_binding(model.read_bytes(), card["classes"])}
    card_path(model).write_text(json.dumps(card))


# --- a model file that runs code -------------------------------------------------------------

def code_running_model(folder: Path, marker: Path) -> Path:
    """A skops file whose schema calls numpy.testing's `measure`, which
    compiles and runs a string of code: here, one that writes `marker`.
    Beside it, the default model's card and novelty file."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "evil.skops"
    code = f"open({str(marker)!r}, 'w').write('the model ran code')"
    schema = {"__class__": "measure", "__module__": "numpy.testing._private.utils",
              "__loader__": "ConstructorFromReduceNode", "__id__": 1, "protocol": 2, "_skops_version": "0.16.0",
              "content": {"__class__": "tuple", "__module__": "builtins", "__loader__": "TupleNode", "__id__": 2,
                          "content": [{"__class__": "str", "__module__": "builtins", "__loader__": "JsonNode",
                                       "content": json.dumps(code), "is_json": True, "__id__": 3}]}}
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("schema.json", json.dumps(schema))
    card = json.loads(card_path(DEFAULT_MODEL).read_text())
    shutil.copy(novelty_path(DEFAULT_MODEL), novelty_path(path))
    card["novelty"]["file"] = novelty_path(path).name
    write_card(path, card)   # even a card that matches it
    return path


def test_the_payload_is_real_skops_with_the_old_prefix_trust_runs_it(tmp_path):
    """The test's payload does run code when skops is told to trust what the
    old loader trusted (every type named sklearn.*, numpy.*, scipy.*), so the
    refusals below are of a real attack, not of a broken file."""
    import skops.io as sio
    marker = tmp_path / "marker"
    path = code_running_model(tmp_path / "m", marker)
    untrusted = sio.get_untrusted_types(file=path)
    assert untrusted == ["numpy.testing._private.utils.measure"]
    assert all(t.startswith(("sklearn.", "numpy.", "scipy.")) for t in untrusted)
    sio.load(path, trusted=untrusted)
    assert marker.read_text() == "the model ran code"
    marker.unlink()
    with pytest.raises(WorkbookError, match=r"evil\.skops: refusing a model that holds the type "
                                            r"'numpy\.testing\._private\.utils\.measure'"):
        load_model(path)
    assert not marker.exists()


MODEL_COMMANDS = {
    "recognize": lambda m, out: ["recognize", "--world", "1", "--model", m, "--out", out],
    "run": lambda m, out: ["run", "--world", "1", "--model", m, "--out", out],
    "run --clutter": lambda m, out: ["run", "--clutter", "1", "--model", m, "--out", out],
    "clutter": lambda m, out: ["clutter", "--scenes", "1", "--model", m, "--png", Path(out) / "c.png"],
}


def test_every_command_that_takes_a_model_is_in_the_payload_test():
    import argparse
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    taking = {name for name, p in sub.choices.items() if any("--model" in a.option_strings for a in p._actions)}
    assert {"recognize", "run", "clutter"} <= taking
    assert taking <= {c.split()[0] for c in MODEL_COMMANDS}, taking


@pytest.mark.parametrize("command", sorted(MODEL_COMMANDS))
def test_the_code_running_model_is_refused_by_every_model_command(tmp_path, command):
    marker = tmp_path / "marker"
    model = code_running_model(tmp_path / "model", marker)
    out = tmp_path / "out"
    rc, stdout, stderr = run_cli(*MODEL_COMMANDS[command](model, out), cwd=tmp_path)
    assert not marker.exists(), "the model ran code"
    assert_refused(rc, stdout, stderr, [model, "numpy.testing._private.utils.measure"], out_dir=out)


# --- models, cards and novelty files ---------------------------------------------------------

def test_a_skops_file_holding_a_trusted_non_model_is_refused_not_replaced(tmp_path):
    import skops.io as sio
    from sklearn.pipeline import Pipeline
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import SVC
    card = json.loads(card_path(DEFAULT_MODEL).read_text())
    card.pop("novelty")
    for name, obj, needle in [("array", np.zeros(3), "expected the workbook's pipeline"),
                              ("dict", {"a": 1}, "expected the workbook's pipeline"),
                              ("scaler", StandardScaler(), "expected the workbook's pipeline"),
                              ("unfitted", Pipeline([("scale", StandardScaler()), ("svm", SVC())]), "not fitted")]:
        path = tmp_path / f"{name}.skops"
        path.write_bytes(sio.dumps(obj))
        write_card(path, card)
        with pytest.raises(WorkbookError, match=needle) as info:
            load_model(path)
        assert str(path) in str(info.value)


def test_a_fitted_model_of_the_wrong_size_is_refused(tmp_path):
    import skops.io as sio
    from workbook.learning import make_model
    rng = np.random.default_rng(0)
    card = json.loads(card_path(DEFAULT_MODEL).read_text())
    card.pop("novelty")
    for name, X, y, needle in [("features", rng.random((16, 5)), np.arange(16) % 8, "takes 5 features"),
                               ("classes", rng.random((16, 99)), np.arange(16) % 3, "card's 8 classes")]:
        path = tmp_path / f"{name}.skops"
        path.write_bytes(sio.dumps(make_model("linear", 1.0).fit(X, y)))
        write_card(path, card)
        with pytest.raises(WorkbookError, match=needle):
            load_model(path)


def card_cases():
    base = json.loads(card_path(DEFAULT_MODEL).read_text())
    reordered = {**base, "classes": base["classes"][1:] + base["classes"][:1]}
    yield "classes reordered", reordered, False, "binding"
    yield "classes reordered and rebound by hand", {**reordered, "binding": "0" * 16}, False, "binding"
    yield "no binding", {k: v for k, v in base.items() if k != "binding"}, False, "binding"
    yield "classes a string", {**base, "classes": "bis"}, True, "classes"
    yield "classes repeated", {**base, "classes": ["soap"] * 8}, True, "classes"
    yield "class name with a newline", {**base, "classes": ["soap\n"] + base["classes"][1:]}, True, "classes"
    yield "no features", {k: v for k, v in base.items() if k != "features"}, True, "features"
    yield "features a list", {**base, "features": [1, 2]}, True, "features"
    yield "features key a number", {**base, "features": {**base["features"], "key": 3}}, True, "features"
    yield "novelty a string", {**base, "novelty": "x"}, True, "novelty"
    yield "novelty file ../", {**base, "novelty": {**base["novelty"], "file": "../default.novelty.npz"}}, True, \
        "novelty.file"
    yield "novelty file absolute", {**base, "novelty": {**base["novelty"], "file": str(novelty_path(DEFAULT_MODEL))}}, \
        True, "novelty.file"
    yield "novelty file missing", {**base, "novelty": {k: v for k, v in base["novelty"].items() if k != "file"}}, \
        True, "novelty.file"
    yield "threshold a string", {**base, "novelty": {**base["novelty"], "threshold": "1"}}, True, "novelty.threshold"
    yield "threshold negative", {**base, "novelty": {**base["novelty"], "threshold": -1}}, True, "novelty.threshold"
    yield "threshold NaN", {**base, "novelty": {**base["novelty"], "threshold": float("nan")}}, True, \
        "novelty.threshold"
    yield "a list", [1, 2], True, "expected a JSON object"


@pytest.mark.parametrize("name, card, rebind, needle", list(card_cases()), ids=[c[0] for c in card_cases()])
def test_a_bad_model_card_is_refused_naming_the_field(tmp_path, name, card, rebind, needle):
    model = copy_default_model(tmp_path)
    if isinstance(card, dict) and "novelty" in card and isinstance(card["novelty"], dict) and \
            card["novelty"].get("file") == "default.novelty.npz":
        card = {**card, "novelty": {**card["novelty"], "file": novelty_path(model).name}}
    write_card(model, card, rebind) if isinstance(card, dict) else card_path(model).write_text(json.dumps(card))
    with pytest.raises(WorkbookError, match=needle) as info:
        load_model(model)
    assert "m.card.json" in str(info.value) or "m.skops" in str(info.value)


def test_a_card_that_is_not_utf8_or_not_json_is_refused_with_its_line(tmp_path):
    model = copy_default_model(tmp_path)
    card_path(model).write_bytes(b'{"classes":\n "\xff"}')
    with pytest.raises(WorkbookError, match=r"m\.card\.json:2: not UTF-8"):
        load_model(model)
    card_path(model).write_text('{"classes":\n\n [1,}')
    with pytest.raises(WorkbookError, match=r"m\.card\.json:3: the model card is not valid: not JSON"):
        load_model(model)


def novelty_cases():
    yield "empty arrays", {"reference": np.zeros((0, 96), np.float32), "labels": np.zeros(0, np.int32)}, "reference"
    yield "wrong width", {"reference": np.zeros((8, 10), np.float32), "labels": np.arange(8, dtype=np.int32)}, \
        "reference"
    yield "no labels", {"reference": np.zeros((8, 96), np.float32)}, "expected the arrays reference and labels"
    yield "a class without references", {"reference": np.zeros((8, 96), np.float32),
                                         "labels": np.zeros(8, np.int32)}, "labels"
    yield "labels out of range", {"reference": np.zeros((8, 96), np.float32),
                                  "labels": np.arange(8, dtype=np.int32) + 5}, "labels"
    yield "NaN references", {"reference": np.full((8, 96), np.nan, np.float32),
                             "labels": np.arange(8, dtype=np.int32)}, "reference"


@pytest.mark.parametrize("name, arrays, needle", list(novelty_cases()), ids=[c[0] for c in novelty_cases()])
def test_a_bad_novelty_file_is_refused(tmp_path, name, arrays, needle):
    import hashlib
    from workbook.learning import write_npz
    model = copy_default_model(tmp_path)
    npath = novelty_path(model)
    write_npz(arrays, str(npath))
    card = json.loads(card_path(model).read_text())
    card["novelty"]["sha256"] = hashlib.sha256(npath.read_bytes()).hexdigest()[:16]   # a card that matches it
    write_card(model, card)
    with pytest.raises(WorkbookError, match=needle) as info:
        load_model(model)
    assert str(npath) in str(info.value)


def test_a_huge_model_file_is_refused_without_reading_it(tmp_path):
    model = copy_default_model(tmp_path)
    with open(model, "r+b") as f:
        f.truncate(5 * 10 ** 9)   # sparse: 5 GB that take no room on the disk
    with pytest.raises(WorkbookError, match=r"m\.skops: too large: 5000000000 bytes"):
        load_model(model)


def test_a_cloud_header_that_claims_more_than_the_file_holds_is_refused(tmp_path):
    from workbook.geometry import Cloud, load_cloud
    cloud = Cloud(np.random.default_rng(0).random((50, 3)), np.full((50, 3), 0.5))
    for suffix, old, new in ((".pcd", b"POINTS 50", b"POINTS 1000000"), (".ply", b"vertex 50", b"vertex 1000000")):
        data = cloud.save(tmp_path / f"ok{suffix}").read_bytes()
        bad = tmp_path / f"bad{suffix}"
        bad.write_bytes(data.replace(old, new).replace(b"WIDTH 50", b"WIDTH 1000000"))
        with pytest.raises(WorkbookError, match="the header claims") as info:
            load_cloud(bad)
        assert str(bad) in str(info.value)
        (tmp_path / f"junk{suffix}").write_bytes(b"")
        with pytest.raises(WorkbookError, match="junk"):
            load_cloud(tmp_path / f"junk{suffix}")


# --- YAML ------------------------------------------------------------------------------------

LAUGHS = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{n}: &{n} [{', '.join(['*' + p] * 10)}]\n" for p, n in zip("abcdefgh", "bcdefghi"))

YAML_CASES = [
    ("not UTF-8", b"objects:\n  soap: \xff\xfe\n", 2, "not UTF-8"),
    ("a NUL", b"objects:\n  so\x00ap: 1\n", 2, "control character U+0000"),
    ("a control character", b"objects: {}\npalettes: \x1b[31m\n", 2, "control character U+001B"),
    ("1000 deep", b"objects: " + b"[" * 1000 + b"]" * 1000 + b"\n", 1, "nested deeper than"),
    ("an unhashable key", b"objects:\n  {[1, 2]: 3}\n", 2, "a mapping key must be a plain value"),
    ("billion laughs", LAUGHS.encode(), None, "once its aliases are expanded"),
    ("a recursive alias", b"objects: &a [1, *a]\n", 1, "refers to a collection it is inside of"),
    ("a 400-digit number", b"objects:\n  soap:\n    mass: 1" + b"0" * 400 + b"\n", 3, "a number of 401 characters"),
    ("a duplicate key", b"objects: {}\nobjects: {}\n", 2, "duplicate key"),
    ("a tab", b"objects:\n\tsoap: 1\n", 2, "malformed YAML"),
]


@pytest.mark.parametrize("name, text, line, needle", YAML_CASES, ids=[c[0] for c in YAML_CASES])
def test_bad_yaml_is_one_line_with_the_file_and_line(tmp_path, capfd, name, text, line, needle):
    path = tmp_path / "cat.yaml"
    path.write_bytes(text)
    with pytest.raises(WorkbookError, match=re.escape(needle)) as info:
        load_yaml(path)
    assert str(info.value).startswith(f"{path}:{line}:" if line else f"{path}:")
    assert len(str(info.value)) < 400
    rc, out, err = run_main(capfd, "catalogue", "--catalogue", path)
    assert_refused(rc, out, err, [f"{path}:{line}:" if line else path, needle])


def test_exponent_floats_are_numbers():
    from workbook.base import parse_yaml
    assert parse_yaml("a: -2e-05\nb: 1E5\nc: 1.5e+3\nd: 7\ne: 1.0\nf: '1e5'\n", "x.yaml") == \
        {"a": -2e-05, "b": 1e5, "c": 1500.0, "d": 7, "e": 1.0, "f": "1e5"}


def test_files_that_are_not_regular_files_are_refused_without_blocking(tmp_path):
    fifo = tmp_path / "cat.yaml"
    os.mkfifo(fifo)   # no writer: opening it for reading would block forever
    rc, out, err = run_cli("catalogue", "--catalogue", fifo, timeout=60)
    assert_refused(rc, out, err, [fifo, "FIFO"])
    rc, out, err = run_cli("perceive", "--world", fifo.with_name("w.yaml"), "--out", tmp_path / "o", timeout=60)
    assert_refused(rc, out, err, ["w.yaml", "file not found"], out_dir=tmp_path / "o")


@pytest.mark.parametrize("path, needle", [
    ("/dev/zero", "FIFO, socket or device"), ("/tmp", "got a folder"), ("a\x00b.yaml", "NUL"),
    ("x" * 300 + ".yaml", "longer than 255 bytes"), ("no/such.yaml", "file not found")])
def test_odd_paths_are_refused(capfd, path, needle):
    rc, out, err = run_main(capfd, "catalogue", "--catalogue", path)
    assert_refused(rc, out, err, [needle])


# --- the fields of every file type -----------------------------------------------------------

def mutate(data, keys, value):
    """A deep copy of `data` with the entry at `keys` set to `value` (or removed if value is DELETE)."""
    data = json.loads(json.dumps(data))
    node = data
    for k in keys[:-1]:
        node = node[k]
    if value is DELETE:
        del node[keys[-1]]
    else:
        node[keys[-1]] = value
    return data


DELETE = object()
HUGE = 10 ** 30
BAD_VALUES = [("a string", "abc"), ("null", None), ("NaN", float("nan")), ("infinite", float("inf")),
              ("negative", -1), ("huge", HUGE), ("a list", [1]), ("a mapping", {"a": 1}), ("true", True)]


def bad_catalogues(tmp_path):
    """(label, catalogue text, needle) for many mutations of the built-in catalogue."""
    base = yaml.safe_load(DEFAULT_CATALOGUE.read_text())
    cases = []
    for field in ("size", "mass", "friction", "yaw"):
        for label, value in BAD_VALUES:
            if field == "yaw" and label == "negative":
                continue
            cases.append((f"soap.{field} {label}", mutate(base, ["objects", "soap", field], value), f"soap.{field}"))
    cases += [
        ("size of 2 numbers", mutate(base, ["objects", "soap", "size"], [0.1, 0.1]), "soap.size"),
        ("a 100 m box", mutate(base, ["objects", "soap", "size"], [100.0, 0.1, 0.1]), "soap.size"),
        ("no mass", mutate(base, ["objects", "soap", "mass"], DELETE), "soap.mass"),
        ("shape a list", mutate(base, ["objects", "soap", "shape"], ["box"]), "soap.shape"),
        ("unknown shape", mutate(base, ["objects", "soap", "shape"], "cone"), "soap.shape"),
        ("texture a string", mutate(base, ["objects", "soap", "texture"], "x"), "soap.texture"),
        ("texture seed -1", mutate(base, ["objects", "soap", "texture", "seed"], -1), "soap.texture.seed"),
        ("texture seed huge", mutate(base, ["objects", "soap", "texture", "seed"], HUGE), "soap.texture.seed"),
        ("pattern a list", mutate(base, ["objects", "soap", "texture", "pattern"], [1]), "soap.texture.pattern"),
        ("unknown palette", mutate(base, ["objects", "soap", "texture", "palette"], "nope"), "soap.texture.palette"),
        ("colour without #", mutate(base, ["palettes", "fresh", 0], "e6edf5"), "palettes.fresh"),
        ("colour with a newline", mutate(base, ["palettes", "fresh", 0], "#e6edf5\n"), "palettes.fresh"),
        ("palettes a list", mutate(base, ["palettes"], [1]), "palettes"),
        ("objects a list", mutate(base, ["objects"], [1]), "objects"),
        ("objects empty", mutate(base, ["objects"], {}), "objects"),
        ("an object a list", mutate(base, ["objects", "soap"], [1]), "objects.soap"),
    ]
    name_cases = {"soap\n": "objects.'soap\\n'", "x" * 300: "objects.", "../x": "objects.'../x'", "": "objects."}
    for name, needle in name_cases.items():
        cat = json.loads(json.dumps(base))
        cat["objects"][name] = cat["objects"].pop("soap")
        cases.append((f"name {name[:10]!r}", cat, needle))
    return cases


def mesh_catalogue(tmp_path, mesh_text=None, mesh_name="m.obj", texture=None, extra=None):
    """A one-object mesh catalogue in tmp_path, with its OBJ (and texture) files."""
    if mesh_text is not None:
        (tmp_path / mesh_name).write_text(mesh_text)
    obj = {"shape": "mesh", "mesh": mesh_name, "mass": 0.1}
    if texture is not None:
        (tmp_path / "t.png").write_bytes(texture)
        obj["texture_image"] = "t.png"
    obj.update(extra or {})
    return {"objects": {"thing": obj}}


CUBE = "".join(f"v {x} {y} {z}\n" for x in (0, 0.05) for y in (0, 0.05) for z in (0, 0.05)) + \
    "f 1 2 3\nf 5 6 7\nf 1 5 6\nf 2 4 8\n"


def bad_mesh_catalogues(tmp_path):
    return [
        ("mesh with NaN", mesh_catalogue(tmp_path, CUBE.replace("v 0 0 0", "v nan 0 0"), "nan.obj"), "NaN"),
        ("mesh with inf", mesh_catalogue(tmp_path, CUBE.replace("v 0 0 0", "v inf 0 0"), "inf.obj"), "NaN or infinite"),
        ("mesh with 1e308", mesh_catalogue(tmp_path, CUBE.replace("v 0 0 0", "v 1e308 0 0"), "big.obj"),
         "thing.mesh"),
        ("mesh not an OBJ", mesh_catalogue(tmp_path, "\x89PNG garbage\n", "garbage.obj"), "no vertices"),
        ("mesh a .png", mesh_catalogue(tmp_path, CUBE, "cube.png"), "ending in .obj"),
        ("mesh missing", mesh_catalogue(tmp_path, None, "none.obj"), "file not found"),
        ("mesh path with NUL", mesh_catalogue(tmp_path, None, "a\x00.obj"), "NUL"),
        ("mesh path too long", mesh_catalogue(tmp_path, None, "x" * 300 + ".obj"), "longer than 255"),
        ("mesh a folder", mesh_catalogue(tmp_path, None, "."), "thing.mesh"),
        ("mesh scale 0", mesh_catalogue(tmp_path, CUBE, "c0.obj", extra={"scale": 0}), "thing.scale"),
        ("mesh scaled to 50 m", mesh_catalogue(tmp_path, CUBE, "c1.obj", extra={"scale": 1000}), "thing.mesh"),
        ("texture garbage", mesh_catalogue(tmp_path, CUBE, "c2.obj", texture=b"\x89PNG\r\n\x1a\nnot really"),
         "thing.texture_image"),
        ("texture empty", mesh_catalogue(tmp_path, CUBE, "c3.obj", texture=b""), "thing.texture_image"),
    ]


def test_bad_catalogues_are_refused_naming_file_line_and_field(tmp_path, capfd):
    cases = bad_catalogues(tmp_path) + bad_mesh_catalogues(tmp_path)
    assert len(cases) > 60
    for i, (label, data, needle) in enumerate(cases):
        path = tmp_path / f"cat{i}.yaml"
        path.write_text(yaml.safe_dump(data, allow_unicode=False))
        rc, out, err = run_main(capfd, "catalogue", "--catalogue", path)
        assert_refused(rc, out, err, [f"{path}:", needle])


def test_a_good_mesh_catalogue_still_loads(tmp_path):
    from PIL import Image
    from workbook.world import load_catalogue
    Image.new("RGB", (8, 8), (200, 10, 10)).save(tmp_path / "ok.png")
    data = mesh_catalogue(tmp_path, CUBE, "ok.obj")
    data["objects"]["thing"]["texture_image"] = "ok.png"
    (tmp_path / "ok.yaml").write_text(yaml.safe_dump(data))
    spec = load_catalogue(tmp_path / "ok.yaml")["thing"]
    assert np.allclose(spec.size, [0.05, 0.05, 0.05])


def bad_worlds():
    base = yaml.safe_load((DATA_DIR / "worlds" / "world1.yaml").read_text())
    cases = [(f"pose {label}", mutate(base, ["objects", 0, "pose", 0], value), "objects[0].pose")
             for label, value in BAD_VALUES if label != "negative"]
    cases += [
        ("name ../", mutate(base, ["name"], "../../escape"), "name"),
        ("name with /", mutate(base, ["name"], "a/b"), "name"),
        ("name 300 letters", mutate(base, ["name"], "w" * 300), "name"),
        ("name a list", mutate(base, ["name"], [1]), "name"),
        ("test_scene_num huge", mutate(base, ["test_scene_num"], HUGE), "test_scene_num"),
        ("test_scene_num -1", mutate(base, ["test_scene_num"], -1), "test_scene_num"),
        ("test_scene_num 1.5", mutate(base, ["test_scene_num"], 1.5), "test_scene_num"),
        ("pose far away", mutate(base, ["objects", 0, "pose"], [1e6, 0, 0.7, 0]), "objects[0].pose"),
        ("pose of 3", mutate(base, ["objects", 0, "pose"], [0.5, 0, 0.7]), "objects[0].pose"),
        ("object name a list", mutate(base, ["objects", 0, "name"], ["soap"]), "objects[0]"),
        ("object name with a newline", mutate(base, ["objects", 0, "name"], "soap\n"), "objects[0]"),
        ("unknown object", mutate(base, ["objects", 0, "name"], "teapot"), "unknown object"),
        ("unknown object's instance", mutate(base, ["objects", 0, "name"], "teapot#2"), "unknown object 'teapot'"),
        ("instance #1", mutate(base, ["objects", 0, "name"], "soap#1"), "objects[0]"),
        ("instance #0", mutate(base, ["objects", 0, "name"], "soap#0"), "objects[0]"),
        ("instance #1000", mutate(base, ["objects", 0, "name"], "soap#1000"), "objects[0]"),
        ("instance not a number", mutate(base, ["objects", 0, "name"], "soap#x"), "objects[0]"),
        ("instance alone", mutate(base, ["objects", 0, "name"], "#2"), "objects[0]"),
        ("instance twice", mutate(mutate(base, ["objects", 0, "name"], "soap#2"), ["objects", 1, "name"], "soap#2"),
         "objects[1].name"),
        ("distractor a string", mutate(base, ["objects", 0, "distractor"], "yes"), "objects[0].distractor"),
        ("objects a mapping", mutate(base, ["objects"], {"a": 1}), "objects"),
        ("boxes a mapping", mutate(base, ["boxes"], {"a": 1}), "boxes"),
        ("box arm up", mutate(base, ["boxes"], [{"name": "b", "arm": "up", "group": "red", "colour": "#ffffff",
                                                "position": [0, 0.7, 0.6], "size": [0.3, 0.3, 0.2]}]), "boxes[0].arm"),
        ("box huge", mutate(base, ["boxes"], [{"name": "b", "arm": "left", "group": "red", "colour": "#ffffff",
                                              "position": [0, 0.7, 0.6], "size": [1e9, 0.3, 0.2]}]), "boxes[0].size"),
        ("table height NaN", mutate(base, ["tables"], {"main": {"centre": [0.7, 0], "size": [1, 1],
                                                               "height": float("nan")}}), "tables.main.height"),
        ("distractors a number", mutate(base, ["distractors"], 3), "distractors"),
        ("distractors missing", mutate(base, ["distractors"], "nope.yaml"), "file not found"),
    ]
    return cases


def test_bad_worlds_are_refused_and_write_nothing(tmp_path, capfd):
    out = tmp_path / "a" / "out"
    cases = bad_worlds()
    for i, (label, data, needle) in enumerate(cases):
        (tmp_path / "a" / f"w{i}.yaml").parent.mkdir(exist_ok=True)
        (tmp_path / "a" / f"w{i}.yaml").write_text(yaml.safe_dump(data))
    before = files_under(tmp_path)
    for i, (label, data, needle) in enumerate(cases):
        path = tmp_path / "a" / f"w{i}.yaml"
        rc, stdout, err = run_main(capfd, "perceive", "--world", path, "--out", out)
        assert_refused(rc, stdout, err, [f"{path}", needle], out_dir=out)
    assert files_under(tmp_path) == before


def test_a_world_name_with_dotdot_writes_nothing_outside_out(tmp_path):
    world = yaml.safe_load((DATA_DIR / "worlds" / "world1.yaml").read_text())
    world["name"] = "../../escaped"
    path = tmp_path / "a" / "b" / "w.yaml"
    path.parent.mkdir(parents=True)
    path.write_text(yaml.safe_dump(world))
    before = files_under(tmp_path)
    out = tmp_path / "a" / "b" / "out"
    rc, stdout, err = run_cli("perceive", "--world", path, "--out", out)
    assert_refused(rc, stdout, err, [path, "name"], out_dir=out)
    assert files_under(tmp_path) == before


def test_a_world_whose_scene_has_no_pick_list_names_the_world_file(tmp_path, capfd):
    world = yaml.safe_load((DATA_DIR / "worlds" / "world1.yaml").read_text())
    world["test_scene_num"] = 7
    path = tmp_path / "w.yaml"
    path.write_text(yaml.safe_dump(world))
    line = path.read_text().splitlines().index("test_scene_num: 7") + 1
    for argv in (["recognize", "--world", path, "--out", tmp_path / "o"], ["grade", path, "--world", path],
                 ["run", "--world", path, "--out", tmp_path / "o"]):
        if argv[0] == "grade":
            argv[1] = tmp_path / "req.yaml"
            argv[1].write_text("object_list: []\n")
        rc, out, err = run_main(capfd, *argv)
        assert_refused(rc, out, err, [f"{path}:{line}: test_scene_num", "no built-in pick list"],
                       out_dir=tmp_path / "o")


def test_bad_pick_lists_are_refused(tmp_path, capfd):
    base = yaml.safe_load((DATA_DIR / "pick_lists" / "pick_list_1.yaml").read_text())
    cases = [("unknown group", mutate(base, ["object_list", 0, "group"], "blue"), "object_list[0].group"),
             ("unknown object", mutate(base, ["object_list", 0, "name"], "teapot"), "unknown object"),
             ("name with a newline", mutate(base, ["object_list", 0, "name"], "soap\n"), "object_list[0]"),
             ("name a mapping", mutate(base, ["object_list", 0, "name"], {"a": 1}), "object_list[0]"),
             ("an instance, not an object", mutate(base, ["object_list", 0, "name"], "soap#2"), "object_list[0]"),
             ("too many", mutate(base, ["object_list"], base["object_list"] * 40), "object_list"),
             ("object_list a string", mutate(base, ["object_list"], "abc"), "object_list"),
             ("test_scene_num huge", mutate(base, ["test_scene_num"], HUGE), "test_scene_num")]
    for i, (label, data, needle) in enumerate(cases):
        path = tmp_path / f"p{i}.yaml"
        path.write_text(yaml.safe_dump(data))
        for argv in (["recognize", "--world", "1", "--pick-list", path, "--out", tmp_path / "o"],
                     ["run", "--world", "1", "--pick-list", path, "--out", tmp_path / "o"],
                     ["grade", DATA_DIR / "pick_lists" / "pick_list_1.yaml", "--world", "1", "--pick-list", path]):
            rc, out, err = run_main(capfd, *argv)
            assert_refused(rc, out, err, [path, needle], out_dir=tmp_path / "o")


def good_requests():
    pose = {"position": {"x": 0.5, "y": 0.0, "z": 0.7}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}
    return {"object_list": [{"test_scene_num": 1, "arm_name": "left", "object_name": "soap",
                             "pick_pose": pose, "place_pose": pose}]}


def test_bad_requests_are_refused_by_grade(tmp_path, capfd):
    base = good_requests()
    entry = ["object_list", 0]
    cases = [("object_name a list", mutate(base, entry + ["object_name"], ["soap"]), "object_list[0].object_name"),
             ("object_name a mapping", mutate(base, entry + ["object_name"], {"a": 1}), "object_list[0].object_name"),
             ("object_name unknown", mutate(base, entry + ["object_name"], "teapot"), "object_list[0].object_name"),
             ("arm up", mutate(base, entry + ["arm_name"], "up"), "object_list[0].arm_name"),
             ("other scene", mutate(base, entry + ["test_scene_num"], 2), "object_list[0].test_scene_num"),
             ("no orientation", mutate(base, entry + ["pick_pose", "orientation"], DELETE), "pick_pose"),
             ("cut after a position", mutate(base, entry + ["place_pose"], DELETE), "missing place_pose"),
             ("position NaN", mutate(base, entry + ["pick_pose", "position", "x"], float("nan")),
              "pick_pose.position.x"),
             ("position huge", mutate(base, entry + ["pick_pose", "position", "x"], HUGE), "pick_pose.position.x"),
             ("position a string", mutate(base, entry + ["place_pose", "position", "y"], "0"), "place_pose.position.y"),
             ("quaternion zero", mutate(base, entry + ["pick_pose", "orientation", "w"], 0.0), "orientation"),
             ("an extra key", mutate(base, entry + ["colour"], "red"), "unexpected key"),
             ("an instance, not an object", mutate(base, entry + ["object_name"], "soap#2"),
              "object_list[0].object_name"),
             ("more than 100", {"object_list": base["object_list"] * 101}, "object_list"),
             ("entry a string", mutate(base, entry, "soap"), "object_list[0]"),
             ("object_list a mapping", {"object_list": {"a": 1}}, "object_list")]
    for i, (label, data, needle) in enumerate(cases):
        path = tmp_path / f"r{i}.yaml"
        path.write_text(yaml.safe_dump(data))
        rc, out, err = run_main(capfd, "grade", path, "--world", "1")
        assert_refused(rc, out, err, [path, needle])
    good = tmp_path / "good.yaml"
    good.write_text(yaml.safe_dump(base))
    from workbook.world import load_catalogue
    from workbook.recognition import load_requests
    assert [r["object_name"] for r in load_requests(good, load_catalogue(), 1)] == ["soap"]


# --- command-line values and output paths ----------------------------------------------------

COMMANDS_WITH_SEED = ["perceive", "capture", "train", "recognize", "grade", "clutter", "run"]


def test_out_of_range_command_line_values_are_refused(tmp_path, capfd):
    out = tmp_path / "out"
    cases = [[c, "--seed", "-1"] + (["x.yaml"] if c == "grade" else []) for c in COMMANDS_WITH_SEED]
    cases += [["capture", "--workers", "0"], ["run", "--workers", "0"], ["capture", "--workers", "-2"],
              ["capture", "--samples-per-object", "0"], ["clutter", "--scenes", "0"], ["run", "--attempts", "0"],
              ["run", "--clutter", "-1"], ["perceive", "--seed", str(2 ** 70)]]
    for argv in cases:
        if "--out" not in argv and argv[0] not in ("grade", "clutter"):
            argv = argv + ["--out", out if argv[0] != "train" else out / "m.skops"]
        rc, stdout, err = run_main(capfd, *argv)
        option = next(a for a in argv if a.startswith("--") and a != "--out")
        assert_refused(rc, stdout, err, [option], out_dir=out)


def test_usage_errors_are_one_line(capfd):
    for argv in (["perceive", "--seed", "abc"], ["nosuch"], ["perceive", "--method", "x"], []):
        capfd.readouterr()
        with pytest.raises(SystemExit) as info:
            main(argv)
        captured = capfd.readouterr()
        assert info.value.code == 2 and captured.out == ""
        assert len(captured.err.splitlines()) == 1 and captured.err.startswith("error: "), captured.err


def test_output_paths_that_cannot_be_written_are_refused_before_anything_runs(tmp_path, capfd):
    a_file = tmp_path / "file"
    a_file.write_text("x")
    folder = tmp_path / "folder.png"
    folder.mkdir()
    cases = [(["perceive", "--world", "1", "--out", a_file], "--out", "is a file"),
             (["perceive", "--world", "1", "--out", a_file / "sub"], "--out", "which is a file"),
             (["perceive", "--world", "1", "--out", tmp_path / "o", "--cloud", a_file / "c.pcd"], "--cloud",
              "which is a file"),
             (["perceive", "--world", "1", "--out", tmp_path / "o", "--cloud", tmp_path / "c.xyz"], "--cloud",
              ".pcd or .ply"),
             (["clutter", "--png", folder], "--png", "got a folder"),
             (["clutter", "--png", a_file / "c.png"], "--png", "which is a file"),
             (["clutter", "--png", tmp_path / "c.jpg"], "--png", ".png"),
             (["capture", "--out", a_file], "--out", "is a file"),
             (["recognize", "--out", a_file / "x"], "--out", "which is a file"),
             (["run", "--out", a_file], "--out", "is a file"),
             (["train", "--out", tmp_path / "m.pkl"], "--out", ".skops"),
             (["train", "--report", a_file], "--report", "is a file")]
    before = files_under(tmp_path)
    for argv, option, needle in cases:
        rc, out, err = run_main(capfd, *argv)
        assert_refused(rc, out, err, [option, needle])
    assert files_under(tmp_path) == before


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into a read-only folder")
def test_a_read_only_out_folder_is_refused(tmp_path, capfd):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(stat.S_IRUSR | stat.S_IXUSR)
    rc, out, err = run_main(capfd, "perceive", "--world", "1", "--out", ro / "x")
    assert_refused(rc, out, err, ["--out", "read-only"])


@pytest.mark.skipif(not os.path.isdir("/proc/sys"), reason="needs Linux's /proc/sys, a read-only file system")
def test_an_out_folder_on_a_read_only_file_system_is_refused(capfd):
    for argv in (["perceive", "--world", "1", "--out", "/proc/sys/x"], ["clutter", "--png", "/proc/sys/x/c.png"]):
        rc, out, err = run_main(capfd, *argv)
        assert_refused(rc, out, err, ["/proc/sys/x", "read-only"])


# --- capture folders -------------------------------------------------------------------------

@pytest.fixture(scope="module")
def tiny_capture(tmp_path_factory):
    from workbook.learning import capture
    out = tmp_path_factory.mktemp("capture")
    capture(out, samples_per_object=2, seed=0, workers=1, progress=False)
    return out


def test_corrupt_capture_folders_are_refused_by_train(tmp_path, capfd, tiny_capture):
    chunk = sorted((tiny_capture / "chunks").glob("*.npz"))[0]
    with np.load(chunk) as z:
        arrays = {k: z[k] for k in z.files}

    def folder(i, manifest=None, chunk_arrays=None):
        d = tmp_path / f"c{i}"
        shutil.copytree(tiny_capture, d)
        if manifest is not None:
            (d / "capture.json").write_text(manifest)
        if chunk_arrays is not None:
            np.savez(d / "chunks" / chunk.name, **chunk_arrays)
        return d
    good = json.loads((tiny_capture / "capture.json").read_text())
    cases = [(dict(manifest="{not json"), "capture.json:1: not JSON"),
             (dict(manifest="[1, 2]"), "capture.json: expected a JSON object"),
             (dict(manifest=json.dumps({k: v for k, v in good.items() if k != "objects"})), "capture.json: objects"),
             (dict(manifest=json.dumps({**good, "objects": "soap"})), "capture.json: objects"),
             (dict(manifest=json.dumps({**good, "config": []})), "capture.json: config"),
             (dict(manifest=json.dumps({**good, "config": {**good["config"], "seed": "0"}})), "config.seed"),
             (dict(chunk_arrays={k: v for k, v in arrays.items() if k != "points"}), "no array 'points'"),
             (dict(chunk_arrays={**arrays, "sizes": arrays["sizes"] + 1}), "sizes"),
             (dict(chunk_arrays={**arrays, "points": arrays["points"][:, :2]}), "points"),
             (dict(chunk_arrays={**arrays, "colors": np.full_like(arrays["colors"], np.nan)}), "colors"),
             (dict(chunk_arrays={**arrays, "views": np.array(["a", "b"])}), "views")]
    for i, (kw, needle) in enumerate(cases):
        d = folder(i, **kw)
        out = tmp_path / f"o{i}"
        rc, stdout, err = run_main(capfd, "train", "--data", d, "--out", out / "m.skops", "--report", out / "r")
        assert_refused(rc, stdout, err, [str(d), needle], out_dir=out)
        rc, stdout, err = run_main(capfd, "capture", "--out", d, "--samples-per-object", "2", "--workers", "1")
        if "manifest" in kw:   # a capture folder whose manifest is bad is not resumed or overwritten silently
            assert_refused(rc, stdout, err, [str(d), "--overwrite"])
    garbage = folder("g")
    (garbage / "chunks" / chunk.name).write_bytes(b"PK\x03\x04 garbage")
    rc, stdout, err = run_main(capfd, "train", "--data", garbage, "--out", tmp_path / "g" / "m.skops",
                               "--report", tmp_path / "g" / "r")
    assert_refused(rc, stdout, err, [chunk.name, "unreadable capture chunk"], out_dir=tmp_path / "g")


def test_a_temporary_file_a_killed_chunk_write_left_is_not_read(tmp_path, tiny_capture):
    from workbook.learning import chunk_files, load_capture
    before = load_capture(tiny_capture)
    d = tmp_path / "cap"
    shutil.copytree(tiny_capture, d)
    chunk = sorted((d / "chunks").glob("*.npz"))[0]
    # The names atomic_write's mkstemp gives a chunk being written: hidden, beside it, ending in .npz.
    (d / "chunks" / f".{chunk.stem}.k3j2x9.npz").write_bytes(chunk.read_bytes()[:100])   # cut by a SIGKILL
    (d / "chunks" / f".{chunk.stem}.a1b2c3.npz").write_bytes(chunk.read_bytes())         # whole, not renamed yet
    assert len(list((d / "chunks").glob("*.npz"))) == len(list((tiny_capture / "chunks").glob("*.npz"))) + 2
    assert [p.name for p in chunk_files(d, before["names"])] == \
        [p.name for p in chunk_files(tiny_capture, before["names"])]
    after = load_capture(d)
    assert after["hash"] == before["hash"] and len(after["clusters"]) == len(before["clusters"])
    np.testing.assert_array_equal(after["labels"], before["labels"])


def test_capture_checks_its_arguments_before_writing(tmp_path, capfd):
    out = tmp_path / "cap"
    for argv in (["--workers", "0"], ["--seed", "-1"], ["--samples-per-object", "0"],
                 ["--catalogue", tmp_path / "none.yaml"]):
        rc, stdout, err = run_main(capfd, "capture", "--out", out, *argv)
        assert rc == 2 and not out.exists(), (argv, err)


# --- one place for errors --------------------------------------------------------------------

def test_an_unexpected_error_is_one_line_saying_it_is_a_bug(monkeypatch, capfd):

    def broken(args):
        raise RuntimeError("something\nbroke")
    monkeypatch.setattr("workbook.cli._catalogue.cmd_catalogue", broken)
    capfd.readouterr()
    assert main(["catalogue", "--json"]) == 1
    captured = capfd.readouterr()
    assert captured.out == "" and len(captured.err.splitlines()) == 1 and "a bug in the workbook" in captured.err
    assert "Traceback" not in captured.err and "RuntimeError" in captured.err
    assert main(["catalogue", "--json", "--debug"]) == 1
    captured = capfd.readouterr()
    assert "Traceback" in captured.err and "a bug in the workbook" in captured.err.splitlines()[-1]


def test_json_stdout_holds_only_json_whatever_c_libraries_print(monkeypatch, capfd):

    def noisy(args):
        os.write(1, b"WARNING from C\n")
        print("a Python print")
        return {"ok": 1}
    monkeypatch.setattr("workbook.cli._catalogue.cmd_catalogue", noisy)
    capfd.readouterr()
    assert main(["catalogue", "--json"]) == 0
    captured = capfd.readouterr()
    assert json.loads(captured.out) == {"ok": 1}
    assert "WARNING from C" not in captured.out + captured.err and "a Python print" in captured.err


def test_a_value_that_is_not_json_is_never_printed_as_json(monkeypatch, capfd):
    monkeypatch.setattr("workbook.cli._catalogue.cmd_catalogue", lambda args: {"x": float("nan")})
    capfd.readouterr()
    assert main(["catalogue", "--json"]) == 1
    assert capfd.readouterr().out == ""


# --- interrupting and killing a capture ------------------------------------------------------

def _start_capture(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    # 2 400 views: far more than are done before the signal (480 were all done in the 5 s this once waited)
    proc = subprocess.Popen([sys.executable, "-m", "workbook", "capture", "--samples-per-object", "300", "--out",
                             str(tmp_path / "cap"), "--workers", "2", "--json"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    import psutil
    parent = psutil.Process(proc.pid)
    for _ in range(1200):   # up to 2 minutes of polls for the workers to take their first chunks
        workers = [c for c in parent.children() if "LokyProcess" in " ".join(c.cmdline())]
        if len(workers) == 2 and (tmp_path / "cap" / "chunks").is_dir():
            break
        time.sleep(0.1)
    for _ in range(1200):   # a first chunk written: the workers are busy with the next ones
        if any(not p.name.startswith(".") for p in (tmp_path / "cap" / "chunks").glob("*.npz")):   # not a temporary
            break
        time.sleep(0.1)
    return proc, parent.children(recursive=True)


def _gone(processes, polls=300):
    import psutil
    for _ in range(polls):
        alive = [p for p in processes if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]
        if not alive:
            return True
        time.sleep(0.1)
    for p in alive:   # leave nothing behind, whatever the test says
        p.kill()
    return False


def test_ctrl_c_during_capture_is_one_line_and_leaves_no_workers(tmp_path):
    proc, children = _start_capture(tmp_path)
    assert children
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and out == ""
    assert err.splitlines() == ["interrupted; run the same command to resume"], err
    assert _gone(children)


def test_killing_a_capture_ends_its_workers(tmp_path):
    proc, children = _start_capture(tmp_path)
    assert any("LokyProcess" in " ".join(c.cmdline()) for c in children)
    proc.kill()
    proc.communicate(timeout=60)
    assert _gone(children, polls=300), "joblib workers outlived the killed capture"


def test_odd_model_files_are_refused(tmp_path, capfd):
    (tmp_path / "folder.skops").mkdir()
    os.symlink("/dev/zero", tmp_path / "zero.skops")
    fifo_card = copy_default_model(tmp_path, "fifocard")
    card_path(fifo_card).unlink()
    os.mkfifo(card_path(fifo_card))   # a card nobody writes: reading it would block
    deep = copy_default_model(tmp_path, "deep")
    with zipfile.ZipFile(deep, "w") as archive:
        archive.writestr("schema.json", "[" * 100_000 + "]" * 100_000)
    many = copy_default_model(tmp_path, "many")
    with zipfile.ZipFile(many, "w") as archive:
        for i in range(10_001):
            archive.writestr(f"{i}.npy", b"")
    pickled = tmp_path / "p.skops"
    pickled.write_bytes(b"\x80\x04K\x01.")
    cases = [(tmp_path / "folder.skops", "got a folder"), (tmp_path / "zero.skops", "FIFO, socket or device"),
             (fifo_card, "fifocard.card.json: expected a regular model card"), (deep, "corrupted or foreign"),
             (many, "10000 files"), (pickled, "refusing a pickle"), (tmp_path / "none.skops", "not found")]
    for model, needle in cases:
        rc, out, err = run_main(capfd, "recognize", "--world", "1", "--model", model, "--out", tmp_path / "o")
        assert_refused(rc, out, err, [needle], out_dir=tmp_path / "o")


def test_a_world_named_after_its_file_gets_a_plain_name(tmp_path):
    from workbook.world import load_world
    world = yaml.safe_load((DATA_DIR / "worlds" / "world1.yaml").read_text())
    world.pop("name")
    path = tmp_path / "..my world!.yaml"
    path.write_text(yaml.safe_dump(world))
    assert load_world(path).name == "my_world_"
