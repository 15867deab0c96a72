"""Issue 19, Must show 5: bench/capture.py captures primitives, imported
meshes and hand-written mesh entries with 2048-pixel textures side by side
(the timings are the benchmark's to print, not the tests' to assert), and a
texture bigger than the camera can use is drawn from a 512-pixel copy."""
import importlib.util
import json
from pathlib import Path

import numpy as np
from PIL import Image

from workbook.world import MAX_TEXTURE_SIDE, camera_texture

BENCH = Path(__file__).resolve().parent.parent / "bench" / "capture.py"


def test_the_capture_benchmark_runs_primitives_meshes_and_big_textures_side_by_side(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("bench_capture", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.main(["--samples-per-object", "2", "--workers", "1", "--out", str(tmp_path / "cap"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for run in ("primitives", "meshes", "hand_written"):
        assert out[run]["views"] + out[run]["missed"] == 16 and out[run]["ratio"] > 0 and out[run]["cpu_ratio"] > 0
    assert out["primitives"]["ratio"] == out["primitives"]["cpu_ratio"] == 1.0 and out["hand_written_texture"] == 2048
    assert all(t == [512, 512] for t in out["mesh_textures"]) and all(300 <= f <= 600 for f in out["mesh_faces"])
    assert (tmp_path / "cap" / "capture.json").is_file()   # the primitives' capture, for bench/train.py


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
