"""Property-based fuzzing (Hypothesis) of the readers of untrusted files.

The property, for the YAML loaders, the catalogue, world, pick-list and
requests readers, the model card and novelty loaders: whatever the bytes
or the structure, the reader returns a valid result (the type its docstring
names, every documented bound holding: `valid_*` below) or raises a
WorkbookError whose message is one line naming the file, never any other
exception. Example counts are kept small for CI. Hypothesis draws new
examples on every run and keeps the ones that failed in its example
database (out/.hypothesis, which git ignores) to try first next time; with
the CI variable set the runs are derandomised (the same examples every run,
no database), so CI is repeatable and writes nothing outside its tmp folders.
"""
import hashlib
import json
import math
import os
import re
import shutil
import tempfile
from datetime import date, datetime
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings, strategies as st
from hypothesis.database import DirectoryBasedExampleDatabase

from workbook.world import (DATA_DIR, MAX_ANGLE, MAX_BOXES, MAX_EXTENT, MAX_FRICTION, MAX_HEIGHT, MAX_MASS,
                            MAX_OBJECTS, MAX_PLACED, MAX_REACH, MAX_SCENE_NUM, MAX_TABLES, SHAPES, WORLD_NAME, Catalogue,
                            ObjectSpec, PickItem, PickList, World, load_catalogue, load_pick_list, load_world)
from workbook.base import (DEFAULT_CATALOGUE, DEFAULT_MODEL, INSTANCE, MAX_DEPTH, LineDict, WorkbookError, load_yaml,
                           valid_name)
from workbook.learning import Classifier, MAX_CLASSES, card_path, model_binding, novelty_path, write_npz, load_model
from workbook.recognition import MAX_POSITION, MAX_REQUESTS, load_requests

ROOT = Path(__file__).resolve().parents[1]
IN_CI = bool(os.environ.get("CI"))
FUZZ = settings(max_examples=40, deadline=None, derandomize=IN_CI,
                database=None if IN_CI else DirectoryBasedExampleDatabase(ROOT / "out" / ".hypothesis"),
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


def holds(reader, path: Path, named=None, valid=None):
    """Run `reader(path)`: a result that passes `valid(result)` (the
    reader's documented type and bounds), or a one-line WorkbookError naming
    `path` (or `named`: the folder, for a model whose card or novelty file
    is at fault). Returns the result, or None for an error."""
    try:
        result = reader(path)
    except WorkbookError as exc:
        message = str(exc)
        assert "\n" not in message and len(message) <= 700, message[:200]
        assert str(named or path) in message, message
        return None
    assert valid is not None, "every reader's result is checked"
    valid(result)
    return result


# --- what a valid result is, reader by reader (each from the reader's docstring and bounds) -------

YAML_SCALARS = (type(None), bool, int, float, str, bytes, date, datetime)


def valid_yaml(data, depth: int = 1):
    """load_yaml: plain YAML values; every mapping a LineDict with a line for each key; at most MAX_DEPTH levels."""
    assert depth <= MAX_DEPTH
    if isinstance(data, dict):
        assert isinstance(data, LineDict) and set(data.lines) == set(data), type(data)
        assert all(isinstance(k, YAML_SCALARS) and isinstance(data.line(k), int) and data.line(k) >= 1 for k in data)
        for v in data.values():
            valid_yaml(v, depth + 1)
    elif isinstance(data, list):
        for v in data:
            valid_yaml(v, depth + 1)
    else:
        assert isinstance(data, YAML_SCALARS), type(data)


def finite_in(values, low, high) -> bool:
    return all(isinstance(v, float) and math.isfinite(v) and low <= v <= high for v in values)


def valid_catalogue(cat):
    """load_catalogue: a Catalogue of 1 to MAX_OBJECTS ObjectSpecs keyed by their plain names, each within the bounds."""
    assert isinstance(cat, Catalogue) and 1 <= len(cat) <= MAX_OBJECTS
    for name, spec in cat.objects.items():
        assert isinstance(spec, ObjectSpec) and spec.name == name and valid_name(name)
        assert spec.shape in SHAPES
        assert len(spec.size) == 3 and finite_in(spec.size, 1e-300, MAX_EXTENT) and min(spec.size) > 0
        assert finite_in([spec.mass], 1e-300, MAX_MASS) and spec.mass > 0
        assert finite_in([spec.friction], 1e-300, MAX_FRICTION) and spec.friction > 0
        assert finite_in([spec.yaw, *spec.rpy], -MAX_ANGLE, MAX_ANGLE)
        assert (spec.mesh is not None) == (spec.shape == "mesh")
        assert spec.mesh is None or spec.mesh.is_file()


def valid_world(world):
    """load_world: a World with a file-safe name, a scene number in range, at most MAX_PLACED
    placements named as instances, each pose six finite numbers within reach."""
    assert isinstance(world, World) and isinstance(world.name, str) and WORLD_NAME.fullmatch(world.name)
    assert type(world.test_scene_num) is int and 0 <= world.test_scene_num <= MAX_SCENE_NUM
    assert len(world.objects) <= MAX_PLACED and len(world.tables) <= MAX_TABLES and len(world.boxes) <= MAX_BOXES
    assert len({p.name for p in world.objects}) == len(world.objects)   # instances are distinct
    for p in world.objects:
        assert INSTANCE.fullmatch(p.name) and isinstance(p.distractor, bool)
        assert len(p.pose) == 6 and all(isinstance(v, float) and math.isfinite(v) for v in p.pose)
        x, y, z, *angles = p.pose
        assert abs(x) <= MAX_REACH and abs(y) <= MAX_REACH and -1.0 <= z <= MAX_HEIGHT
        assert all(abs(a) <= MAX_ANGLE for a in angles)


def valid_pick_list(pick_list, catalogue=None, groups=("red", "green")):
    """load_pick_list: a PickList of at most MAX_PLACED PickItems, names of the catalogue, groups of `groups`."""
    catalogue = catalogue or load_catalogue()
    assert isinstance(pick_list, PickList) and len(pick_list.items) <= MAX_PLACED
    n = pick_list.test_scene_num
    assert n is None or (type(n) is int and 0 <= n <= MAX_SCENE_NUM)
    for item in pick_list.items:
        assert isinstance(item, PickItem) and item.name in catalogue and item.group in groups


def valid_requests(requests, catalogue=None, test_scene_num=3):
    """load_requests: at most MAX_REQUESTS entries, each with the five keys checked, and the pick
    and place positions as (3,) finite metres within MAX_POSITION."""
    catalogue = catalogue or load_catalogue()
    assert isinstance(requests, list) and len(requests) <= MAX_REQUESTS
    for r in requests:
        assert r["test_scene_num"] == test_scene_num and r["arm_name"] in ("left", "right")
        assert r["object_name"] in catalogue
        for key in ("pick", "place"):
            xyz = np.asarray(r[key])
            assert xyz.shape == (3,) and np.isfinite(xyz).all() and (np.abs(xyz) <= MAX_POSITION).all()


def valid_classifier(classifier):
    """load_model: a Classifier whose classes are 2 to MAX_CLASSES distinct names, the card's in its
    order; a pipeline that scores the features' width; an unknown-object test (if the card has one)
    of finite non-negative histograms, every class among its labels, at the card's threshold."""
    assert isinstance(classifier, Classifier)
    classes = classifier.classes
    assert isinstance(classes, tuple) and 2 <= len(classes) <= MAX_CLASSES and len(set(classes)) == len(classes)
    assert all(valid_name(c) for c in classes) and list(classes) == classifier.card["classes"]
    scores = classifier.pipeline.decision_function(np.zeros((3, classifier.features.size)))
    assert scores.shape in ((3, len(classes)), (3,))
    test = classifier.novelty
    assert (test is None) == ("novelty" not in classifier.card)
    if test is not None:
        assert test.reference.ndim == 2 and test.reference.shape[1] == 3 * classifier.features.colour_bins
        assert np.isfinite(test.reference).all() and (test.reference >= 0).all()
        assert np.array_equal(np.unique(test.labels), np.arange(len(classes)))
        assert test.threshold == classifier.card["novelty"]["threshold"] and test.threshold >= 0


# Values of every kind a YAML or JSON file can hold, and some that are trouble.
scalars = st.one_of(
    st.none(), st.booleans(), st.integers(), st.integers(min_value=10 ** 20, max_value=10 ** 400),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=30),
    st.sampled_from(["soap", "box", "mesh", "#a1b2c3", "left", "right", "red", "green", "../x", "soap\n",
                     "-2e-05", "1e400", "pybullet_data/duck.obj", "x" * 300, "", "\x00"]))
structures = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=5), st.dictionaries(st.one_of(st.text(max_size=12), st.integers()), inner, max_size=5)),
    max_leaves=25)


def replace_somewhere(data, draw_path, value):
    """`data` (a JSON-like structure) with the node at `draw_path` (a list of
    indices into successive containers) replaced by `value`."""
    data = json.loads(json.dumps(data))
    if not draw_path or not isinstance(data, (dict, list)) or not data:
        return value
    node = data
    for step in draw_path:
        keys = list(node) if isinstance(node, dict) else list(range(len(node)))
        key = keys[step % len(keys)]
        child = node[key]
        if isinstance(child, (dict, list)) and child and step != draw_path[-1]:
            node = child
            continue
        node[key] = value
        break
    return data


def dump(data) -> str:
    return yaml.safe_dump(data, allow_unicode=True, default_flow_style=False)


def yaml_file(folder: Path, text) -> Path:
    path = folder / "f.yaml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8", "surrogatepass"))
    return path


@pytest.fixture(scope="module")
def folder():
    with tempfile.TemporaryDirectory() as d:
        yield Path(d)


@FUZZ
@given(st.binary(max_size=300))
def test_load_yaml_on_random_bytes(folder, data):
    holds(load_yaml, yaml_file(folder, data), valid=valid_yaml)


@FUZZ
@given(st.text(alphabet=st.sampled_from(list("ab:-[]{}&*!|>'\"#%@ \n\t,?.0123eE+\x07")), max_size=200))
def test_load_yaml_on_yaml_like_text(folder, text):
    holds(load_yaml, yaml_file(folder, text), valid=valid_yaml)


EXPONENT_FLOAT = re.compile(r"^[-+]?(?:[0-9][0-9_]*)?(?:\.[0-9_]*)?[eE][-+]?[0-9]+$")


def same_data(got, wrote) -> bool:
    """`got` (load_yaml's) equals `wrote` (a JSON-like structure), NaN equal to NaN; a string that
    reads as a YAML 1.2 exponent float ('-2e-05', which PyYAML writes unquoted) may come back as
    that float, as load_yaml documents."""
    a, b = got, wrote
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, float) and isinstance(b, str) and EXPONENT_FLOAT.match(b):
        return a == float(b.replace("_", ""))
    if isinstance(a, dict) and isinstance(b, dict):
        return set(a) == set(b) and all(same_data(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same_data(x, y) for x, y in zip(a, b))
    return type(a) is type(b) and a == b


@FUZZ
@given(structures)
def test_load_yaml_reads_back_what_yaml_wrote(folder, data):
    """A valid result is the data itself: what PyYAML's safe_dump wrote comes back equal (or is refused
    in one line, for a bound: a number of more than 40 characters)."""
    got = holds(load_yaml, yaml_file(folder, dump(data)), valid=valid_yaml)
    assert got is None or same_data(got, data), (got, data)


BASES = {   # kind: (a valid file's data, its reader, what a valid result is)
    "catalogue": (yaml.safe_load(DEFAULT_CATALOGUE.read_text()), load_catalogue, valid_catalogue),
    "world": (yaml.safe_load((DATA_DIR / "worlds" / "world3.yaml").read_text()), load_world, valid_world),
    "pick list": (yaml.safe_load((DATA_DIR / "pick_lists" / "pick_list_3.yaml").read_text()),
                  lambda p: load_pick_list(p, load_catalogue(), groups=["red", "green"]), valid_pick_list),
    "requests": ({"object_list": [{"test_scene_num": 3, "arm_name": "left", "object_name": "soap",
                                   "pick_pose": {"position": {"x": 0.5, "y": 0.0, "z": 0.7},
                                                 "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                                   "place_pose": {"position": {"x": 0.0, "y": 0.7, "z": 0.6},
                                                  "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}}]},
                 lambda p: load_requests(p, load_catalogue(), 3), valid_requests),
}


@pytest.mark.parametrize("kind", sorted(BASES))
def test_readers_on_random_structures(folder, kind):
    base, reader, valid = BASES[kind]

    @FUZZ
    @given(structures)
    def whole(data):
        holds(reader, yaml_file(folder, dump(data)), valid=valid)

    @FUZZ
    @given(st.lists(st.integers(min_value=0, max_value=50), min_size=1, max_size=5), structures)
    def one_field(path, value):
        holds(reader, yaml_file(folder, dump(replace_somewhere(base, path, value))), valid=valid)

    whole()
    one_field()
    assert holds(reader, yaml_file(folder, dump(base)), valid=valid) is not None   # the unmutated file is read


@pytest.fixture(scope="module")
def model_copy():
    with tempfile.TemporaryDirectory() as d:
        model = Path(d) / "m.skops"
        shutil.copy(DEFAULT_MODEL, model)
        shutil.copy(novelty_path(DEFAULT_MODEL), novelty_path(model))
        card = json.loads(card_path(DEFAULT_MODEL).read_text())
        card["novelty"]["file"] = novelty_path(model).name
        yield model, card


def test_the_card_loader_on_random_cards(model_copy):
    model, base = model_copy

    @FUZZ
    @given(st.lists(st.integers(min_value=0, max_value=50), min_size=1, max_size=4), structures, st.booleans())
    def card_field(path, value, rebind):
        card = replace_somewhere(base, path, value)
        if rebind and isinstance(card, dict) and isinstance(card.get("classes"), list):
            try:
                card["binding"] = model_binding(model.read_bytes(), card["classes"])
            except TypeError:   # classes that JSON cannot hold
                pass
        card_path(model).write_text(json.dumps(card))
        holds(load_model, model, model.parent, valid=valid_classifier)

    @FUZZ
    @given(st.binary(max_size=200))
    def card_bytes(data):
        card_path(model).write_bytes(data)
        holds(load_model, model, model.parent, valid=valid_classifier)

    card_field()
    card_bytes()
    card_path(model).write_text(json.dumps(base))
    assert list(load_model(model).classes) == base["classes"]


def test_the_novelty_loader_on_random_arrays(model_copy):
    model, base = model_copy
    dtypes = st.sampled_from([np.float32, np.float64, np.int32, np.int64, np.uint8, np.bool_, np.complex64])

    @FUZZ
    @given(st.integers(0, 20), st.integers(0, 120), dtypes, st.integers(-3, 12), dtypes,
           st.sampled_from(["reference", "labels", "other"]), st.booleans())
    def arrays(rows, width, ref_type, label_offset, label_type, drop, keep_all):
        rng = np.random.default_rng(rows * 1000 + width)
        content = {"reference": (rng.random((rows, width)) * 3).astype(ref_type),
                   "labels": ((np.arange(rows) + label_offset) % 9).astype(label_type)}
        if not keep_all:
            content.pop(drop, None)
        npath = novelty_path(model)
        write_npz(content, str(npath))
        card = json.loads(json.dumps(base))
        card["novelty"]["sha256"] = hashlib.sha256(npath.read_bytes()).hexdigest()[:16]
        card["binding"] = model_binding(model.read_bytes(), card["classes"])
        card_path(model).write_text(json.dumps(card))
        holds(load_model, model, model.parent, valid=valid_classifier)

    arrays()
    shutil.copy(novelty_path(DEFAULT_MODEL), novelty_path(model))
    card_path(model).write_text(json.dumps(base))
    assert len(load_model(model).novelty.reference) > 0


def test_each_validity_check_refuses_a_result_outside_its_bounds():
    """The checks above can fail: each refuses a valid result with one documented bound broken."""
    from dataclasses import replace
    cat = load_catalogue()
    spec = next(iter(cat))
    world = load_world(3)
    pick_list = load_pick_list(3, cat, groups=["red", "green"])
    good_request = {"test_scene_num": 3, "arm_name": "left", "object_name": spec.name,
                    "pick": np.zeros(3), "place": np.zeros(3)}
    classifier = load_model(DEFAULT_MODEL)
    broken = [
        (valid_yaml, {"a": 1}),                                                        # a plain dict: no lines
        (valid_catalogue, replace(cat, objects={**cat.objects, spec.name: replace(spec, mass=-1.0)})),
        (valid_catalogue, replace(cat, objects={**cat.objects, spec.name: replace(spec, size=(0.1, 0.1, math.nan))})),
        (valid_world, replace(world, objects=[replace(world.objects[0], pose=(math.nan,) + world.objects[0].pose[1:])])),
        (valid_world, replace(world, test_scene_num=-1)),
        (valid_pick_list, replace(pick_list, items=[PickItem(pick_list.items[0].name, "blue")])),
        (valid_requests, [{**good_request, "pick": np.array([0.0, math.inf, 0.0])}]),
        (valid_requests, [{**good_request, "arm_name": "middle"}]),
        (valid_classifier, replace(classifier, classes=classifier.classes[::-1])),
    ]
    for check, result in broken:
        with pytest.raises(AssertionError):
            check(result)
    for check, result in [(valid_catalogue, cat), (valid_world, world), (valid_pick_list, pick_list),
                          (valid_requests, [good_request]), (valid_classifier, classifier)]:
        check(result)   # and each passes the unbroken one
