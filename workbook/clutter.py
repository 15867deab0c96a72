"""Seeded random clutter: how recognition fares as objects hide each other.

    records = run_clutter(scenes=50, seed=0)      # one record per placed object
    table = accuracy_by_visibility(records)

Each scene holds 3 to 8 catalogue objects at random places and yaws on the
main table (a quarter of them lying on a side), placed one by one so that no
two interpenetrate or come closer than `CLEARANCE` (as in the test worlds:
Euclidean clustering cannot split objects that touch), then settled by
physics. Seen from the robot, near objects still hide far ones. An object's **visible fraction**
is the number of its pixels in the scene's segmentation buffer over the
number it has when rendered alone from the same camera. Each scene is
perceived and recognised as a test world is; an object counts as labelled
correctly when the cluster made mostly of its points gets its name.
"""
from __future__ import annotations

import warnings

import numpy as np

from .catalogue import Catalogue, load_catalogue
from .errors import WorkbookError

VISIBILITY_BINS = (0.0, 0.25, 0.5, 0.75, 1.0001)
CLEARANCE = 0.025  # metres kept free between objects, as in the test worlds, so clusters can separate


def _place(scene, specs, rng, tries: int = 40):
    """Spawn the objects one by one at random free poses; returns the names placed."""
    import pybullet as pb

    from .capture import CaptureConfig, random_pose
    from .scene import _object_body, object_shapes
    from .worlds import Placement
    config = CaptureConfig(region_x=(0.42, 0.75), region_y=(-0.38, 0.38))
    table_top = scene.world.tables["main"].height
    placed = {}
    for spec in specs:
        shapes = object_shapes(scene.client, spec)
        for _ in range(tries):
            origin, quat = random_pose(rng, spec, config, table_top)
            rpy = pb.getEulerFromQuaternion(quat)
            body = _object_body(scene.client, spec, Placement(spec.name, (*origin, rpy[2], rpy[0], rpy[1])), shapes)
            clash = any(pb.getClosestPoints(body, other, CLEARANCE, physicsClientId=scene.client)
                        for other in placed.values())
            if not clash:
                placed[spec.name] = body
                break
            pb.removeBody(body, physicsClientId=scene.client)
    return placed


def fill_clutter(scene, catalogue: Catalogue, index: int, seed: int):
    """Put scene `index` of the series `seed` into an empty `scene`: 3 to 8
    catalogue objects placed one by one (see `_place`), adopted as the
    scene's objects and settled for a second. Returns (name -> body id, the
    scene's random generator, for whatever else the scene draws). In a
    joblib worker (clutter and run --clutter), the worker ends if its main
    process is killed (scaleout.exit_with_parent)."""
    from .scaleout import exit_with_parent
    exit_with_parent()
    rng = np.random.default_rng(np.random.SeedSequence([seed, index]))
    count = int(rng.integers(3, min(8, len(catalogue)) + 1))
    names = [catalogue.names[i] for i in rng.choice(len(catalogue), count, replace=False)]
    placed = _place(scene, [catalogue[n] for n in names], rng)
    scene.adopt(placed, {n: catalogue[n] for n in placed})
    scene.step(1.0)
    return placed, rng


def clutter_scene(index: int, seed: int, catalogue_path=None, model_path=None, details: bool = False):
    """Build, recognise and score scene `index` of the series `seed`.
    Returns one record per placed object: name, visible fraction, label,
    correct. With `details`, returns (records, {"frame", "cloud",
    "recognition", "matches"}) for a closer look."""
    import pybullet as pb

    from .camera import NO_NOISE, frame_to_cloud
    from .capture import chunk_scene
    from .scene import aabb_corners
    from .classifier import DEFAULT_MODEL, load_model
    from .perception import match_clusters
    from .recognition import recognize

    catalogue = load_catalogue(catalogue_path)
    model, card = load_model(model_path or DEFAULT_MODEL)
    with chunk_scene(catalogue_path) as scene:
        placed, rng = fill_clutter(scene, catalogue, index, seed)
        camera = scene.camera()
        frame = camera.render(seed=int(rng.integers(2**31)))
        cloud = frame_to_cloud(frame)
        # Visible fraction: pixels in the scene over pixels when alone.
        seen = np.bincount(frame.labels[frame.labels >= 0], minlength=len(scene.labels))
        poses = {n: pb.getBasePositionAndOrientation(b, physicsClientId=scene.client) for n, b in placed.items()}
        alone = np.zeros(len(scene.labels))
        for k, name in enumerate(scene.labels):
            for other, body in placed.items():
                if other != name:
                    pb.resetBasePositionAndOrientation(body, [0, 0, -10], [0, 0, 0, 1], physicsClientId=scene.client)
            corners = aabb_corners(scene, placed[name])
            solo = camera.render(noise=NO_NOISE, window=camera.window_around(corners, margin=0.1))
            alone[k] = np.sum(solo.labels == k)
            for other, body in placed.items():
                pb.resetBasePositionAndOrientation(body, *poses[other], physicsClientId=scene.client)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec = recognize(cloud, model, card)
    matches = match_clusters(rec.perception, cloud)
    label_of = {}
    for m, label in zip(matches, rec.labels):
        if m.object is not None and m.purity >= 0.5 and m.object not in label_of:
            label_of[m.object] = label
    records = []
    for k, name in enumerate(scene.labels):
        fraction = float(seen[k] / alone[k]) if alone[k] else 0.0
        label = label_of.get(name)
        records.append({"scene": index, "object": name, "visible": round(min(fraction, 1.0), 4),
                        "label": label, "correct": label == name})
    if details:
        return records, {"frame": frame, "cloud": cloud, "recognition": rec, "matches": matches}
    return records


def run_clutter(scenes: int = 50, seed: int = 0, catalogue=None, model=None, workers: int = -1,
                progress: bool = False, backend=None) -> list:
    """All records of `scenes` scenes of the series `seed`, in scene order,
    the scenes run on `backend` (a `scaleout.Backend`; default: `workers`
    joblib processes here)."""
    from .scaleout import Backend, worker_path
    if not (isinstance(scenes, int) and scenes >= 1):
        raise WorkbookError(f"expected a whole number of scenes >= 1, got {scenes!r}", field="scenes")
    backend = (backend or Backend(workers=workers)).validate()
    catalogue_path = worker_path(catalogue.path if isinstance(catalogue, Catalogue) else catalogue)
    tasks = [(i, seed, catalogue_path, worker_path(model)) for i in range(scenes)]
    with backend.session() as run:
        by_scene = dict(run(clutter_scene, tasks, desc="clutter", unit="scene", progress=progress))
    return [r for i in range(scenes) for r in by_scene[i]]


def accuracy_by_visibility(records, bins=VISIBILITY_BINS) -> list:
    """Rows of {from, to, objects, correct, accuracy} per visibility bin, then
    one row for every object at least 50% visible."""
    visible = np.array([r["visible"] for r in records])
    correct = np.array([r["correct"] for r in records])
    rows = []
    for lo, hi in zip(bins[:-1], bins[1:]):
        m = (visible >= lo) & (visible < hi)
        rows.append({"from": lo, "to": min(hi, 1.0), "objects": int(m.sum()), "correct": int(correct[m].sum()),
                     "accuracy": float(correct[m].mean()) if m.any() else None})
    m = visible >= 0.5
    rows.append({"from": 0.5, "to": 1.0, "objects": int(m.sum()), "correct": int(correct[m].sum()),
                 "accuracy": float(correct[m].mean()) if m.any() else None, "summary": True})
    return rows
