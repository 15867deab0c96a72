"""Check: perception and recognition give the same bits after a change for speed.

    python bench/identical.py record DIR     # once, on main: every perceive call of the jobs, saved
    python bench/identical.py hash DIR       # replay them with this checkout's code, print one digest each

`record` runs the main job on worlds 1-3 (`run --world all`, into
DIR/out, whose files a later run must match byte for byte; 19 calls),
renders FRAME_SEEDS noisy frames of each of worlds 1-3, and runs the 50 + 50
clutter scenes of the close and spread families (in this process), and
saves every cloud `perceive` was given, with its parameters and normals
stage, to DIR/calls.pkl (the clouds are inputs: rendering and physics are
not what a perception change touches). `hash` perceives each saved cloud
again and, where the call came with the features' normals (recognition's),
labels its clusters with the default model; it hashes the segments (each
point's component before sizing, and its label), the clusters' points,
colours, normals and weights, the centroids, the features, labels,
confidences and novelty distances, and prints one sha256 per family of
calls and one over all of them. Two checkouts agree bit for bit when the
digests match.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import pickle
import sys
import warnings
from pathlib import Path

import numpy as np

FRAME_SEEDS = 28   # frames per world: with the main job's 19 calls, 103 frames of worlds 1-3


def record(folder: Path) -> int:
    import workbook.perception as perception
    calls, family = [], ["run"]
    original = perception.perceive

    def recording(cloud, params=None, normals=None):
        calls.append((family[0], cloud, params, normals))
        return original(cloud, params, normals)

    perception.perceive = recording   # before the modules that import it load it (the package's own name wins)
    from workbook.cli import main as cli
    from workbook.jobs import run_clutter
    folder.mkdir(parents=True, exist_ok=True)
    status = cli(["run", "--world", "all", "--out", str(folder / "out")])
    records = {}
    for name in ("close", "spread"):
        family[0] = name
        got = run_clutter(scenes=50, seed=0, workers=1, family=name)
        records[name] = json.loads(json.dumps(got, default=str))
    (folder / "clutter.json").write_text(json.dumps(records, sort_keys=True))
    calls += world_frames()
    with open(folder / "calls.pkl", "wb") as f:
        pickle.dump(calls, f)
    print(f"recorded {len(calls)} perceive calls: "
          + ", ".join(f"{n} {sum(c[0] == n for c in calls)}" for n in ("run", "frames", "close", "spread")))
    return status


def world_frames(seeds: int = FRAME_SEEDS) -> list:
    """Recognition's calls on `seeds` noisy frames of the robot's camera in each of worlds 1-3."""
    from workbook.perception import GridNormals
    from workbook.recognition import default_classifier
    from workbook.sim import Camera, build_scene, frame_to_cloud
    stage = GridNormals(default_classifier().features)
    calls = []
    for world in (1, 2, 3):
        with build_scene(world) as scene:
            camera = Camera.from_scene(scene)
            calls += [("frames", frame_to_cloud(camera.render(seed=s)), None, stage) for s in range(seeds)]
    return calls


def _feed(h, *arrays):
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str((a.dtype.str, a.shape)).encode())
        h.update(a.tobytes())


def _digest(cloud, params, normals, classifier) -> str:
    from workbook.perception import features_of, perceive
    from workbook.recognition import recognize
    h = hashlib.sha256()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = perceive(cloud, params, normals)
    _feed(h, result.labels, result.centroids, result.objects.points if result.objects is not None else np.zeros(0))
    for c in result.clusters:
        _feed(h, c.points, c.colors, c.weights, c.pixels, c.normals if c.normals is not None else np.zeros(0))
    if normals is not None and result.clusters:
        _feed(h, features_of(result.clusters, classifier.features))
        rec = recognize(result, classifier)
        h.update(json.dumps(rec.labels).encode())
        _feed(h, rec.confidence, rec.novelty, rec.centroids, rec.perception.labels)
        h.update(json.dumps(rec.fragments, sort_keys=True).encode())
    return h.hexdigest()


def replay(folder: Path) -> int:
    from workbook.recognition import default_classifier
    with open(folder / "calls.pkl", "rb") as f:
        calls = pickle.load(f)
    classifier = default_classifier()
    totals = {}
    everything = hashlib.sha256()
    for family, cloud, params, normals in calls:
        d = _digest(cloud, params, normals, classifier)
        totals.setdefault(family, hashlib.sha256()).update(d.encode())
        everything.update(d.encode())
    for family, h in totals.items():
        print(f"{family:7} {sum(c[0] == family for c in calls):4} calls  {h.hexdigest()}")
    print(f"{'all':7} {len(calls):4} calls  {everything.hexdigest()}")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=("record", "frames", "hash"))
    parser.add_argument("folder", type=Path)
    args = parser.parse_args(argv)
    if args.action == "frames":   # add the world frames to a recording made without them
        with open(args.folder / "calls.pkl", "rb") as f:
            calls = [c for c in pickle.load(f) if c[0] != "frames"]
        with open(args.folder / "calls.pkl", "wb") as f:
            pickle.dump(calls + world_frames(), f)
        return 0
    return record(args.folder) if args.action == "record" else replay(args.folder)


if __name__ == "__main__":
    sys.exit(main())
