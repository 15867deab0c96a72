"""Benchmark: training-set capture, in views per second, of primitives and of meshes side by side.

Captures `--samples-per-object` views of each of eight objects (default
500: 4 000 views) from nothing (a fresh folder: a capture resumes from the
chunks it finds), three ways in this process with the same seed and
workers (default every core), one after the other in each of `--repeats`
rounds (the medians are printed, so that a change in the machine's load
falls on all three alike):

* primitives: the built-in catalogue's boxes and cylinder;
* meshes: the same eight objects as Gazebo scans (`tests/model_folders.py`
  `scan_folders`: DAE meshes of about 500 faces, a 1024-pixel photographic
  texture, a rough underside) imported by `import-models` (OBJ + a texture
  of at most 512 pixels a side);
* hand-written: the imported meshes in a catalogue written by hand whose
  `texture_image` is each scan's photo at 2048 pixels a side, as a user
  pointing at a scanner's output would write it.

It prints the seconds per view of each and the ratios to the primitives'
(issue 19 asks for at most 1.5); with `--workers 1` also the CPU time per
view, which a busy machine disturbs far less than the wall clock. The original exercise took 5 to 10 s per
view. The primitives' capture is kept in `--out` (default out/bench/capture,
replaced), where bench/train.py trains on it.

    python bench/capture.py [--samples-per-object N] [--repeats R] [--workers W] [--out DIR] [--json]
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from PIL import Image

from workbook import quick
from workbook.learning import capture
from workbook.jobs import import_models

OUT = "out/bench/capture"
BIG_TEXTURE = 2048   # pixels a side of the hand-written entries' textures
HELPER = Path(__file__).resolve().parent.parent / "tests" / "model_folders.py"


def scan_folders(root: Path) -> list:
    """The eight scan-like Gazebo folders the tests make (tests/model_folders.py), written under `root`."""
    spec = importlib.util.spec_from_file_location("model_folders", HELPER)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.scan_folders(root)


def hand_written(imported: Path, folders: list, target: Path) -> Path:
    """A catalogue like the imported one (`imported`) whose textures are the
    scans' photos scaled up to BIG_TEXTURE pixels (absolute paths)."""
    text = imported.read_text()
    target.parent.mkdir(parents=True, exist_ok=True)
    for folder in folders:
        name = folder.name
        photo = next(p for p in folder.rglob(f"{name}.png"))
        big = target.parent / f"{name}-{BIG_TEXTURE}.png"
        with Image.open(photo) as image:
            image.convert("RGB").resize((BIG_TEXTURE, BIG_TEXTURE), Image.BICUBIC).save(big)
        text = text.replace(f"texture_image: {name}/{name}.png", f"texture_image: {big}")
        text = text.replace(f"mesh: {name}/{name}.obj", f"mesh: {imported.parent / name / (name + '.obj')}")
    target.write_text(text)
    return target


def timed_capture(out: Path, samples: int, catalogue, workers: int, progress: bool) -> dict:
    """Capture into `out` (fresh); returns the manifest with `seconds` and
    `seconds_per_view` (wall clock) and `cpu_per_view` (this process's CPU
    time: the whole capture's with one worker, which joblib runs here, so
    other programs on the machine hardly change it)."""
    t0, c0 = time.perf_counter(), time.process_time()
    manifest = capture(out, samples_per_object=samples, seed=0, catalogue=catalogue, workers=workers,
                       progress=progress)
    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    views = max(manifest["views"] + manifest["missed"], 1)
    return {**manifest, "seconds": seconds, "seconds_per_view": seconds / views, "cpu_per_view": cpu / views}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples-per-object", type=int, default=20 if quick() else 500)
    parser.add_argument("--repeats", type=int, default=1, help="rounds of the three captures (default 1)")
    parser.add_argument("--workers", type=int, default=-1, help="processes (default: one per core)")
    parser.add_argument("--out", default=OUT, help=f"where the primitives' capture is kept (default {OUT})")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fresh = Path(tempfile.mkdtemp(prefix=".capture-", dir=out.parent))   # beside out: renamed into place
    n, show = args.samples_per_object, not args.json
    try:
        with tempfile.TemporaryDirectory(prefix="capture-bench-") as tmp:
            tmp = Path(tmp)
            folders = scan_folders(tmp / "models")
            imported = import_models(folders, tmp / "mesh" / "catalogue.yaml")
            written = hand_written(tmp / "mesh" / "catalogue.yaml", folders, tmp / "hand" / "catalogue.yaml")
            timed_capture(tmp / "warm-up", 1, None, args.workers, False)   # the first capture pays for imports
            catalogues = {"primitives": None, "meshes": tmp / "mesh" / "catalogue.yaml", "hand_written": written}
            rounds = {k: [] for k in catalogues}
            for r in range(max(args.repeats, 1)):
                for k, catalogue in catalogues.items():
                    folder = fresh if k == "primitives" else tmp / f"cap-{k}"
                    shutil.rmtree(folder, ignore_errors=True)
                    rounds[k].append(timed_capture(folder, n, catalogue, args.workers, show))
            runs = {k: {**v[0], **{key: statistics.median(m[key] for m in v)
                                   for key in ("seconds", "seconds_per_view", "cpu_per_view")}}
                    for k, v in rounds.items()}
    except BaseException:
        shutil.rmtree(fresh, ignore_errors=True)
        raise
    shutil.rmtree(out, ignore_errors=True)
    fresh.rename(out)
    base, base_cpu = runs["primitives"]["seconds_per_view"], runs["primitives"]["cpu_per_view"]
    one = args.workers == 1   # only then is the capture's CPU time this process's
    result = {"benchmark": "capture", "samples_per_object": n, "repeats": max(args.repeats, 1), "out": str(out),
              "mesh_faces": [o["faces"] for o in imported["objects"]],
              "mesh_textures": [o["texture"] for o in imported["objects"]], "hand_written_texture": BIG_TEXTURE,
              **{k: {"views": r["views"], "missed": r["missed"], "seconds": round(r["seconds"], 1),
                     "views_per_second": round(r["views"] / r["seconds"], 1),
                     "ms_per_view": round(1000 * r["seconds_per_view"], 2),
                     "ratio": round(r["seconds_per_view"] / base, 2),
                     "cpu_ms_per_view": round(1000 * r["cpu_per_view"], 2) if one else None,
                     "cpu_ratio": round(r["cpu_per_view"] / base_cpu, 2) if one else None} for k, r in runs.items()}}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        for k in runs:
            r = result[k]
            print(f"{k:>12}: {r['views']} views in {r['seconds']} s, {r['views_per_second']} views/s, "
                  f"{r['ms_per_view']} ms/view, {r['ratio']:.2f}x the primitives' ({r['missed']} found nothing)"
                  + (f"; CPU {r['cpu_ms_per_view']} ms/view, {r['cpu_ratio']:.2f}x" if one else ""))
        print(f"(meshes of {min(result['mesh_faces'])}-{max(result['mesh_faces'])} faces; issue 19 asks for at most "
              f"1.5x; the original took 5-10 s per view; the primitives' capture is kept in {out})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
