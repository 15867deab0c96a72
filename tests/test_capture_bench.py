"""Issue 19, Must show 5: bench/capture.py captures primitives, imported
meshes and hand-written mesh entries with 2048-pixel textures side by side
(the timings are the benchmark's to print, not the tests' to assert), and a
texture bigger than the camera can use is drawn from a 512-pixel copy."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from conftest import load_bench

from workbook.world import MAX_TEXTURE_SIDE, camera_texture

BENCH = Path(__file__).resolve().parent.parent / "bench" / "capture.py"


def test_a_texture_over_512_pixels_is_drawn_from_a_cached_512_pixel_copy_and_a_small_one_as_it_is(tmp_path,
                                                                                                  monkeypatch):
    monkeypatch.setenv("WORKBOOK_CACHE", str(tmp_path / "cache"))
    rng = np.random.default_rng(0)
    big = tmp_path / "big.png"
    Image.fromarray(rng.integers(0, 255, (1536, 2048, 3), dtype=np.uint8)).save(big)
    small = tmp_path / "small.png"
    Image.fromarray(rng.integers(0, 255, (512, 300, 3), dtype=np.uint8)).save(small)
    assert camera_texture(small) == small
    drawn = camera_texture(big)
    assert drawn.parent == tmp_path / "cache"
    with Image.open(drawn) as image:
        assert image.size == (MAX_TEXTURE_SIDE, 384)   # aspect kept
    stamp = drawn.stat().st_mtime_ns
    assert camera_texture(big) == drawn and drawn.stat().st_mtime_ns == stamp   # made once per contents
    Image.fromarray(rng.integers(0, 255, (1536, 2048, 3), dtype=np.uint8)).save(big)
    assert camera_texture(big) != drawn                                          # new contents, new copy


# --- issue 29: the capture made faster with the same bytes ----------------------------------------

REPO = Path(__file__).resolve().parent.parent


def plain_noise(rgb, depth, labels, noise, rng):
    """The noise as the camera added it before it worked in place: the reference for its bits."""
    from workbook.geometry import NOISE
    depth, labels = depth.copy(), labels.copy()
    valid = np.isfinite(depth)
    z = depth[valid]
    depth[valid] = z + rng.normal(0.0, 1.0, z.shape) * noise.sigma(z)
    rgbf = rgb.astype(np.float64) / 255.0
    if noise.colour_sigma > 0:
        rgbf = rgbf + rng.normal(0.0, noise.colour_sigma, rgbf.shape)
    if noise.speckle > 0:
        idx = np.flatnonzero(valid)
        picked = idx[rng.random(idx.size) < noise.speckle]
        lo, hi = noise.speckle_range
        jump = rng.uniform(lo, hi, picked.size) * rng.choice([-1.0, 1.0], picked.size)
        flat = depth.reshape(-1)
        flat[picked] = np.maximum(flat[picked] + jump, 0.01)
        labels.reshape(-1)[picked] = NOISE
    return (np.clip(rgbf, 0, 1) * 255).round().astype(np.uint8), depth, labels


def test_the_noise_added_in_place_has_the_bits_of_the_plain_way_and_leaves_its_inputs_alone():
    from workbook.sim import NO_NOISE, NoiseModel, add_noise
    rng = np.random.default_rng(7)
    rgb = rng.integers(0, 256, (120, 160, 4), dtype=np.uint8)[:, :, :3]      # a view, as render's is
    depth = rng.uniform(0.4, 3.0, (120, 160))
    depth[rng.random(depth.shape) < 0.2] = np.nan
    labels = rng.integers(-1, 5, depth.shape).astype(np.int32)
    before = (rgb.copy(), depth.copy(), labels.copy())
    for noise in (NoiseModel(), NoiseModel(speckle=0.3, colour_sigma=0.2), NO_NOISE):
        got = add_noise(rgb, depth, labels, noise, np.random.default_rng(3))
        want = plain_noise(rgb, depth, labels, noise, np.random.default_rng(3))
        for g, w in zip(got, want):
            assert g.dtype == w.dtype and np.array_equal(g, w, equal_nan=True)
        assert not np.array_equal(got[1], depth, equal_nan=True) or noise is NO_NOISE
    for b, now in zip(before, (rgb, depth, labels)):
        assert np.array_equal(b, now, equal_nan=True)


def test_a_frame_becomes_the_same_points_with_one_blas_thread_as_with_blas_as_it_comes():
    from workbook.geometry import apply
    from workbook.sim import Frame, Intrinsics, frame_to_cloud, look_at
    from workbook.sim._camera import _backproject
    rng = np.random.default_rng(1)
    depth = rng.uniform(0.5, 3.0, (480, 640)).astype(np.float32)   # a whole frame: BLAS splits such products
    depth[rng.random(depth.shape) < 0.1] = np.nan
    frame = Frame(rng.integers(0, 256, (480, 640, 3), dtype=np.uint8), depth, np.zeros((480, 640), np.int32),
                  Intrinsics(), look_at((0.2, 0.1, 1.4), (0.7, 0.0, 0.7)))
    cloud = frame_to_cloud(frame)
    flat = np.flatnonzero(np.isfinite(depth))
    want = apply(frame.world_from_camera, _backproject(frame.depth, frame.K, flat))   # threads as they come
    assert len(cloud) == len(flat) and np.array_equal(cloud.points, want)


def test_a_capture_worker_parses_each_catalogue_version_once_and_gives_each_chunk_its_own_world(tmp_path):
    from workbook.learning import _capture
    from workbook.world import catalogue_hash
    world = _capture._parsed_world()
    world.objects, world.tables = ["changed"], {}
    again = _capture._parsed_world()
    assert again.objects != ["changed"] and "main" in again.tables      # a fresh copy each time
    path = tmp_path / "catalogue.yaml"
    path.write_text((REPO / "data" / "catalogue.yaml").read_text())
    first = _capture._parsed_catalogue(path, "v1")
    assert _capture._parsed_catalogue(path, "v1") is first              # parsed once per version
    assert _capture._parsed_catalogue(path, "v2") is not first          # another hash: read again
    assert _capture._parsed_catalogue(path, None) is not _capture._parsed_catalogue(path, None)   # no hash: anew
    # capture() passes the catalogue's hash, which changes with any file an object reads
    assert catalogue_hash(first) == catalogue_hash(_capture._parsed_catalogue(None, None))
    path.write_text(path.read_text().replace("mass: 0.1", "mass: 0.2", 1))
    assert catalogue_hash(_capture._parsed_catalogue(path, None)) != catalogue_hash(first)


def baseline_copy(root: Path, edit=None) -> Path:
    """A folder holding this checkout's package as `workbook_main` (bench/capture.py --against), with
    `edit` (text -> text) applied to its learning/_capture.py."""
    import shutil
    shutil.copytree(REPO / "workbook", root / "workbook_main", ignore=shutil.ignore_patterns("__pycache__"))
    for kind in ("data", "models"):
        (root / kind).symlink_to(REPO / kind)
    if edit:
        module = root / "workbook_main" / "learning" / "_capture.py"
        module.write_text(edit(module.read_text()))
    return root


@pytest.mark.parametrize("changed", [False, True], ids=["same code", "another settle time"])
def test_capture_against_another_checkout_passes_on_the_same_data_and_fails_on_other_data(tmp_path, changed):
    """bench/capture.py --against: the three captures side by side with a copy of this checkout (the
    same data: exit 0, and each capture as check_the_three_captures says), or with a copy whose
    settling time differs, said with --data-changed (other data: exit 0 and both data hashes; unsaid,
    the verdict is exit 1)."""
    edit = (lambda text: text.replace("settle: float = 0.25", "settle: float = 0.1")) if changed else None
    if changed:
        assert "settle: float = 0.25" in (REPO / "workbook" / "learning" / "_capture.py").read_text()
    base = baseline_copy(tmp_path / "base", edit)
    run = subprocess.run([sys.executable, str(BENCH), "--samples-per-object", "2", "--workers", "1",
                          "--out", str(tmp_path / "cap"), "--against", str(base), "--json"]
                         + (["--data-changed"] if changed else []),
                         capture_output=True, text=True, cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    assert set(out["against"]) == {"primitives", "meshes", "hand_written"}
    assert all(a["theirs_over_ours"] > 0 for a in out["against"].values())
    check_the_three_captures(out, tmp_path / "cap")
    same = [a["data_hash"] == a["theirs_data_hash"] for a in out["against"].values()]
    assert [a["same_data"] for a in out["against"].values()] == same == [not changed] * 3
    bench = load_bench("capture")
    assert bench.verdict(out, data_changed=changed) == 0
    if changed:
        assert bench.verdict(out, data_changed=False) == 1    # other data, unsaid: the benchmark fails


def check_the_three_captures(out: dict, folder: Path) -> None:
    """bench/capture.py's JSON: the primitives, the imported meshes and the hand-written entries with
    2048-pixel textures each captured (2 views of 8 objects), the meshes' textures drawn at 512 pixels,
    the primitives' capture kept in `folder` for bench/train.py."""
    for run in ("primitives", "meshes", "hand_written"):
        assert out[run]["views"] + out[run]["missed"] == 16 and out[run]["ratio"] > 0 and out[run]["cpu_ratio"] > 0
    assert out["primitives"]["ratio"] == out["primitives"]["cpu_ratio"] == 1.0 and out["hand_written_texture"] == 2048
    assert all(t == [512, 512] for t in out["mesh_textures"]) and all(300 <= f <= 600 for f in out["mesh_faces"])
    assert (folder / "capture.json").is_file()
