"""Property-based fuzzing (Hypothesis) of the readers of untrusted files.

The property, for the YAML loaders, the catalogue, world, pick-list and
requests readers, the model card and novelty loaders: whatever the bytes
or the structure, the reader returns a valid result or raises a
WorkbookError whose message is one line naming the file, never any other
exception. Example counts are kept small for CI, and the runs are
derandomised (the same examples every run) with no example database, so
the suite writes nothing outside its tmp folders.
"""
import hashlib
import json
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings, strategies as st

from workbook.world import DATA_DIR, load_catalogue, load_pick_list, load_world
from workbook.base import DEFAULT_CATALOGUE, DEFAULT_MODEL, WorkbookError, load_yaml
from workbook.learning import card_path, model_binding, novelty_path, write_npz, load_model
from workbook.recognition import load_requests

FUZZ = settings(max_examples=40, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


def holds(reader, path: Path, named=None):
    """Run `reader(path)`: a result, or a one-line WorkbookError naming `path`
    (or `named`: the folder, for a model whose card or novelty file is at fault)."""
    try:
        return reader(path)
    except WorkbookError as exc:
        message = str(exc)
        assert "\n" not in message and len(message) <= 700, message[:200]
        assert str(named or path) in message, message
        return None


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
    holds(load_yaml, yaml_file(folder, data))


@FUZZ
@given(st.text(alphabet=st.sampled_from(list("ab:-[]{}&*!|>'\"#%@ \n\t,?.0123eE+\x07")), max_size=200))
def test_load_yaml_on_yaml_like_text(folder, text):
    holds(load_yaml, yaml_file(folder, text))


BASES = {
    "catalogue": (yaml.safe_load(DEFAULT_CATALOGUE.read_text()), load_catalogue),
    "world": (yaml.safe_load((DATA_DIR / "worlds" / "world3.yaml").read_text()), load_world),
    "pick list": (yaml.safe_load((DATA_DIR / "pick_lists" / "pick_list_3.yaml").read_text()),
                  lambda p: load_pick_list(p, load_catalogue(), groups=["red", "green"])),
    "requests": ({"object_list": [{"test_scene_num": 3, "arm_name": "left", "object_name": "soap",
                                   "pick_pose": {"position": {"x": 0.5, "y": 0.0, "z": 0.7},
                                                 "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                                   "place_pose": {"position": {"x": 0.0, "y": 0.7, "z": 0.6},
                                                  "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}}]},
                 lambda p: load_requests(p, load_catalogue(), 3)),
}


@pytest.mark.parametrize("kind", sorted(BASES))
def test_readers_on_random_structures(folder, kind):
    base, reader = BASES[kind]

    @FUZZ
    @given(structures)
    def whole(data):
        holds(reader, yaml_file(folder, dump(data)))

    @FUZZ
    @given(st.lists(st.integers(min_value=0, max_value=50), min_size=1, max_size=5), structures)
    def one_field(path, value):
        holds(reader, yaml_file(folder, dump(replace_somewhere(base, path, value))))

    whole()
    one_field()
    assert holds(reader, yaml_file(folder, dump(base))) is not None   # the unmutated file is read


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
        holds(load_model, model, model.parent)

    @FUZZ
    @given(st.binary(max_size=200))
    def card_bytes(data):
        card_path(model).write_bytes(data)
        holds(load_model, model, model.parent)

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
        holds(load_model, model, model.parent)

    arrays()
    shutil.copy(novelty_path(DEFAULT_MODEL), novelty_path(model))
    card_path(model).write_text(json.dumps(base))
    assert len(load_model(model).novelty.reference) > 0
