"""Training-set capture: many views of each catalogue object, segmented by the same pipeline as the test scenes.

Choice (`mode="table"`, the default): each object **rests on the table**,
at a random place within the camera's view, turned by a random yaw, standing
upright or (with `lying_fraction`) lying on a random side, and settled by
physics. The camera is the robot's torso camera with the same intrinsics and
noise as the test worlds, and the light is random (`Lighting.random`).
`mode="floating"` is the original's way: the object alone in mid-air in
front of the sensor, in a uniformly random orientation, with no table (so
the pipeline runs without RANSAC). Notebook 06 compares the two.

A view renders only what the pipeline can keep (docs/classifier.md says
why, and what each version changed): the object alone, in a window of
`CAPTURE_MARGIN` (5%) of its size around it (`Camera.render`, the same
pixels as a full frame there; floating, `FLOATING_MARGIN`). The main table
holds it up but is never drawn (version 9), and what is within
`ransac_distance` of its known top, what RANSAC takes away in a scene, is
taken away by `above_table`. The other stages of `perception.perceive`
follow, and the largest cluster (points, colours, normals, weights) is kept.

Work is split into chunks of views of one object. Every view's randomness
comes from its own seed, (seed, object, view), and every chunk simulates in
an empty PyBullet client (each worker thread's own, emptied by
`pb.resetSimulation`, a millisecond against 25 for a new client), so a
chunk's result does not depend on which worker ran it or when. Chunks are
written atomically, uncompressed (zlib cost 57 ms a chunk; the data hash is
the arrays'), as `.npz` files under `DIR/chunks/`; a killed capture resumes
by skipping those already there. Chunks run with joblib or on a Dask
cluster (`scaleout.Backend`); a worker computes a chunk's arrays
(`chunk_arrays`), parsing world 1 and the catalogue once for all its chunks
(the catalogue once per catalogue_hash) and running them with one BLAS
thread (neither changes a stored byte), and the caller writes them.
"""
from __future__ import annotations

import copy
import functools
import json
import os
import time
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pybullet as pb
from scipy.spatial.transform import Rotation
from threadpoolctl import threadpool_limits

from ..sim import (Camera, Lighting, frame_to_cloud, aabb_corners, build_scene, close_spare_client, object_body,
                   object_shapes, spare_client)
from ..world import (BOXES_FILE, LAYOUT_FILE, Catalogue, load_catalogue, catalogue_hash, Placement, load_world,
                     world_path)
from ..base import WorkbookError, excerpt, Backend, exit_with_parent, worker_path, atomic_write, atomic_write_text, check_out_dir
from ..perception import FeatureConfig, GridNormals, cluster_normals, PerceptionParams, pass_through, perceive
from ._capture_files import load_capture, read_manifest

CAPTURE_VERSION = 9  # bump when perception or the capture changes the clusters it stores
CAPTURE_MARGIN = 0.05   # of the object's size, around its bounding box: its outline never on the window's edge
FLOATING_MARGIN = 0.3   # floating views' (their data as in version 7)
CAPTURE_ORDER = ("pass_through", "outlier", "voxel")   # a table view's stages once above_table has run
# Grid clustering, as the default model was captured (the comparator gives the same cluster in ~98% of views).
CAPTURE_PARAMS = PerceptionParams(cluster_method="grid")


@dataclass(frozen=True)
class CaptureConfig:
    """samples_per_object: views per object (count). seed: the capture's seed.
    chunk: views per task (count). region_x, region_y: (low, high) metres,
    where on the main table objects are put. torso: (low, high) metres, the
    range of the torso joint per view (it lowers the camera up to 19 cm, as a
    higher table or a nearer one would look: the challenge world's side
    tables stand at two heights). lying_fraction: share of views with the
    object lying on a side. settle: simulated seconds of physics at most
    (it stops once the object is still: `sim.Scene.step_until_still`)."""

    samples_per_object: int = 500
    seed: int = 0
    chunk: int = 25
    region_x: tuple = (0.45, 0.82)
    region_y: tuple = (-0.3, 0.3)
    torso: tuple = (0.01, 0.2)
    lying_fraction: float = 0.25
    settle: float = 0.25
    mode: str = "table"
    # The normals stored with each cluster, made as FeatureConfig's fields of these names say
    # (training reuses them when its features ask for the same).
    normal_method: str = "grid"
    normal_step: int = 2
    normal_radius: float = 0.02
    normal_max_nn: int = 30

    def features(self):
        """The FeatureConfig whose normals the capture stores."""
        return FeatureConfig(normal_method=self.normal_method, normal_step=self.normal_step,
                             normal_radius=self.normal_radius, normal_max_nn=self.normal_max_nn).validate()

    def validate(self) -> "CaptureConfig":
        if not (isinstance(self.samples_per_object, int) and self.samples_per_object >= 1):
            raise WorkbookError(f"expected a whole number >= 1, got {self.samples_per_object!r}",
                                field="samples_per_object")
        if not (isinstance(self.chunk, int) and self.chunk >= 1):
            raise WorkbookError(f"expected a whole number >= 1, got {self.chunk!r}", field="chunk")
        if self.mode not in ("table", "floating"):
            raise WorkbookError(f"expected table or floating, got {self.mode!r}", field="mode")
        low, high = self.torso
        if not 0.01 <= low <= high <= 0.2:
            raise WorkbookError(f"expected 0.01 <= low <= high <= 0.2 (the torso joint's range, metres), got {self.torso}",
                                field="torso")
        if not 0.0 <= self.lying_fraction <= 1.0:
            raise WorkbookError(f"expected a fraction in [0, 1], got {self.lying_fraction}", field="lying_fraction")
        return self

    def as_dict(self) -> dict:
        d = asdict(self)
        d["version"] = CAPTURE_VERSION
        return d


# --- one chunk's scene ---------------------------------------------------------------------

@functools.lru_cache(maxsize=8)
def _world_parsed(key):
    """World 1, parsed once per `key` (its files' paths, sizes and modification times) in this process."""
    return load_world(1)


@functools.lru_cache(maxsize=8)
def _catalogue_parsed(path: str | None, version: str) -> Catalogue:
    """The catalogue at `path`, parsed once per `version` in this process."""
    return load_catalogue(path)


def _parsed_world():
    """World 1 as chunk_scene and capture_scene start from it, parsed once
    per process while its files stay as they were (path, size and
    modification time of the world file, the layout and the boxes); a copy
    each time, since they change it."""
    try:
        key = tuple((str(f), os.stat(f).st_size, os.stat(f).st_mtime_ns)
                    for f in (world_path(1), LAYOUT_FILE, BOXES_FILE))
    except OSError:
        return load_world(1)   # let it say what is wrong with the file
    return copy.deepcopy(_world_parsed(key))


def _parsed_catalogue(path, version: str | None):
    """The catalogue at `path` (None: the built-in one), parsed once per
    process for each `version`: its catalogue_hash as the caller computed it
    (a hash of every field and of every file an object reads, so an edited
    mesh is read again). Without a version, parsed anew."""
    if version is None:
        return load_catalogue(path)
    return _catalogue_parsed(None if path is None else str(path), version)


def chunk_scene(catalogue, mode: str = "table"):
    """An empty tabletop (or, floating, an empty room) in a new PyBullet
    client, for `catalogue` (a path or a loaded Catalogue): world 1 with no
    objects, as the clutter scenes start from it."""
    world = _parsed_world()
    world.objects = []
    world.name = "capture"
    if mode == "floating":
        world.tables = {}
        world.boxes = []
    return build_scene(world, catalogue, settle=0.0, robot=False)


def capture_scene(catalogue, mode: str = "table", client: int | None = None):
    """What a capture view is rendered in: world 1's main table alone, unseen
    (build_scene's tables_visible), or, floating, nothing, in a new PyBullet client or in
    `client` emptied first (sim.build_scene), for `catalogue` (a path or a
    loaded Catalogue). Each chunk starts from an empty client, so that its
    physics does not depend on what the worker simulated before."""
    world = _parsed_world()
    world.objects = []
    world.name = "capture"
    world.boxes = []
    world.tables = {} if mode == "floating" else {"main": world.tables["main"]}
    return build_scene(world, catalogue, settle=0.0, robot=False, floor=False, tables_visible=False,
                       client=client)


def random_pose(rng, spec, config, table_top):
    """(position of the origin (3,) metres, world frame; quaternion (4,) x, y,
    z, w) of a random resting pose of object `spec` on a table whose top is
    at `table_top` metres: a random yaw, lying on a side with
    `config.lying_fraction`, within `config.region_x` and `region_y`."""
    yaw = rng.uniform(-np.pi, np.pi)
    if rng.random() < config.lying_fraction:
        roll, pitch = [(np.pi / 2, 0.0), (-np.pi / 2, 0.0), (0.0, np.pi / 2), (0.0, -np.pi / 2)][rng.integers(4)]
    else:
        roll, pitch = 0.0, 0.0
    quat = pb.getQuaternionFromEuler([roll, pitch, yaw])
    R = np.array(pb.getMatrixFromQuaternion(quat)).reshape(3, 3)
    # The shape's half extents along world z, to put its lowest point on the table.
    shape_R = R @ np.array(pb.getMatrixFromQuaternion(pb.getQuaternionFromEuler([0, 0, spec.yaw]))).reshape(3, 3)
    half_z = 0.5 * np.abs(shape_R[2]) @ np.array(spec.size)
    centre = np.array([rng.uniform(*config.region_x), rng.uniform(*config.region_y), table_top + half_z + 0.002])
    origin = centre - R @ np.array([0.0, 0.0, spec.height / 2])
    return origin, quat


def capture_view(scene, spec, config, seed_words, params=None, shapes=None):
    """One view: place the object, settle, render around it, take the table
    away by its known plane (see the module doc), segment.
    Returns a dict of arrays (the largest cluster) or None if nothing was found."""
    rng = np.random.default_rng(np.random.SeedSequence(seed_words))
    features = config.features()
    params = params or CAPTURE_PARAMS
    if config.mode == "floating":
        quat = Rotation.random(random_state=rng).as_quat()
        centre = np.array([rng.uniform(*config.region_x), rng.uniform(*config.region_y), 0.8])
        R = np.array(pb.getMatrixFromQuaternion(quat)).reshape(3, 3)
        origin = centre - R @ np.array([0.0, 0.0, spec.height / 2])
        order, margin, top = ("pass_through", "voxel", "outlier"), FLOATING_MARGIN, None
    else:
        top = scene.world.tables["main"].height
        origin, quat = random_pose(rng, spec, config, top)
        order, margin = CAPTURE_ORDER, CAPTURE_MARGIN
    rpy = pb.getEulerFromQuaternion(quat)
    body = object_body(scene.client, spec, Placement(spec.name, (*origin, rpy[2], rpy[0], rpy[1])), shapes)
    try:
        scene.adopt({spec.name: body}, {spec.name: spec})
        if config.mode == "table":
            scene.step_until_still(config.settle, [body])
        camera = Camera.from_scene(scene, torso=rng.uniform(*config.torso) if config.mode == "table" else None)
        corners = aabb_corners(scene, body)
        window = camera.window_around(corners, margin=margin)
        frame = camera.render(lighting=Lighting.random(rng), seed=int(rng.integers(2**31)), window=window)
        cloud = frame_to_cloud(frame)
        if top is not None:
            cloud = above_table(cloud, top, params.ransac_distance)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                result = perceive(cloud, params, GridNormals(features), order)
            except WorkbookError:
                return None
        if not result.clusters:
            return None
        cluster = max(result.clusters, key=len)
        purity = float(np.mean(cluster.labels == 0))
        normals = cluster_normals(cluster, features)
        return {"points": cluster.points.astype(np.float32), "colors": cluster.colors.astype(np.float32),
                "normals": normals.astype(np.float32), "weights": cluster.weights.astype(np.float32),
                "viewpoint": np.asarray(cluster.viewpoint, dtype=np.float32), "purity": purity}
    finally:
        pb.removeBody(body, physicsClientId=scene.client)


def above_table(cloud, top: float, distance: float):
    """The points of `cloud` at least `distance` metres above a level table
    top at height `top` (metres, world frame): what RANSAC leaves of a
    capture view, with the plane known (still organised: a sub-cloud)."""
    return pass_through(cloud, "z", top + distance, np.inf)


def _chunk_path(out: Path, name: str, index: int) -> Path:
    return out / "chunks" / f"{name}_{index:04d}.npz"


def capture_chunk(catalogue_path, name, obj_index, index, config: CaptureConfig, out: str) -> str:
    """Capture views [index*chunk, (index+1)*chunk) of object `name` into one file."""
    path = _chunk_path(Path(out), name, index)
    if not path.exists():
        arrays = chunk_arrays(catalogue_path, name, obj_index, index, config)
        atomic_write(path, lambda tmp: np.savez(tmp, **arrays))
    return str(path)


def chunk_arrays(catalogue_path, name, obj_index, index, config: CaptureConfig,
                 catalogue_version: str | None = None) -> dict:
    """The arrays of chunk `index` of object `name` (views [index*chunk,
    (index+1)*chunk)), computed in this process's PyBullet client, emptied
    first (see capture_scene), and written nowhere:
    the task a worker runs. `catalogue_path` None is the built-in catalogue;
    `catalogue_version` its catalogue_hash, if known: then a worker parses it
    once for all its chunks (else once per chunk)."""
    exit_with_parent()
    catalogue = _parsed_catalogue(catalogue_path, catalogue_version)
    spec = catalogue[name]
    first = index * config.chunk
    views = range(first, min(first + config.chunk, config.samples_per_object))
    # One BLAS thread, as joblib gives its workers: the small products of a view gain nothing from
    # more, and two threads on a busy machine spin (the same bits: the products split no sums).
    with threadpool_limits(1, "blas"), capture_scene(catalogue, config.mode, spare_client()) as scene:
        shapes = object_shapes(scene.client, spec)
        got = [capture_view(scene, spec, config, [config.seed, obj_index, v], shapes=shapes) for v in views]
    kept = [(v, g) for v, g in zip(views, got) if g is not None]
    arrays = {"views": np.array([v for v, _ in kept], dtype=np.int32),
              "sizes": np.array([len(g["points"]) for _, g in kept], dtype=np.int32),
              "purity": np.array([g["purity"] for _, g in kept], dtype=np.float32),
              "viewpoints": np.array([g["viewpoint"] for _, g in kept], dtype=np.float32).reshape(-1, 3),
              "missed": np.array([v for v, g in zip(views, got) if g is None], dtype=np.int32)}
    for key in ("points", "colors", "normals", "weights"):
        parts = [g[key] for _, g in kept]
        arrays[key] = np.concatenate(parts) if parts else np.zeros((0, 3) if key != "weights" else 0, np.float32)
    return arrays


def capture_settings(config: CaptureConfig | None = None, samples_per_object: int | None = None,
                     seed: int | None = None, mode: str | None = None, workers: int | None = None,
                     backend=None) -> tuple:
    """(CaptureConfig, Backend) from `capture`'s arguments, each setting given
    once: `config` or the settings it holds (samples_per_object, seed, mode),
    `backend` or `workers`. Given both, WorkbookError names the setting
    (neither is chosen over the other)."""
    given = {n: v for n, v in (("samples_per_object", samples_per_object), ("seed", seed), ("mode", mode))
             if v is not None}
    if config is not None and given:
        name = next(iter(given))
        raise WorkbookError(f"given both config and {name}: give {name} in the config "
                            f"(CaptureConfig({name}=...)) or leave config out", field=name)
    if backend is not None and workers is not None:
        raise WorkbookError("given both backend and workers: give workers in the backend (Backend(workers=...)) "
                            "or leave backend out", field="workers")
    config = config or CaptureConfig(**given)
    return config, backend or Backend(workers=-1 if workers is None else workers)


def capture(out, samples_per_object: int | None = None, seed: int | None = None, catalogue=None,
            workers: int | None = None, progress: bool = True, config: CaptureConfig | None = None,
            mode: str | None = None, overwrite: bool = False, backend=None) -> dict:
    """Capture `samples_per_object` views of every catalogue object into `out`.

    The settings come from `config` or from samples_per_object, seed and mode
    (default CaptureConfig()'s), and the workers from `backend` or `workers`
    (default one per core): each once (see capture_settings).

    Resumes a killed capture (chunks already written are kept). A folder
    holding a capture made with other settings is refused, or, with
    `overwrite`, emptied first. The chunks run on `backend` (a
    `scaleout.Backend`; default: `workers` joblib processes here) and are
    written here as each comes back. Returns the manifest.
    """
    config, backend = capture_settings(config, samples_per_object, seed, mode, workers, backend)
    config = config.validate()
    if isinstance(config.seed, bool) or not isinstance(config.seed, int) or config.seed < 0:
        raise WorkbookError(f"expected a whole number >= 0, got {excerpt(config.seed)}", field="seed")
    workers = backend.workers
    if isinstance(workers, bool) or not isinstance(workers, int) or not (workers == -1 or workers >= 1):
        raise WorkbookError(f"expected a number of processes >= 1, or -1 for one per core, got {excerpt(workers)}",
                            field="workers")
    catalogue = catalogue if isinstance(catalogue, Catalogue) else load_catalogue(catalogue)
    backend = backend.validate()
    out = check_out_dir(out, "out")
    manifest_path = out / "capture.json"
    identity = json.loads(json.dumps({"config": config.as_dict(), "catalogue": str(catalogue.path),
                                      "catalogue_hash": catalogue_hash(catalogue), "objects": catalogue.names}))
    stale = False
    if manifest_path.exists() or manifest_path.is_symlink():
        try:
            old = read_manifest(manifest_path)
        except WorkbookError as exc:
            if not overwrite:
                raise WorkbookError(f"{exc}; use another --out, delete it, or pass --overwrite") from None
            stale = True
        else:
            stale = {k: old.get(k) for k in identity} != identity
            if stale and not overwrite:
                raise WorkbookError("this folder holds a capture with other settings; use another --out, "
                                    "delete it, or pass --overwrite", file=manifest_path)
    try:
        (out / "chunks").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise WorkbookError(f"cannot create the capture folder ({exc.strerror})", file=out) from None
    if stale:
        for old_file in list((out / "chunks").glob("*.npz")) + list(out.glob("features-*.npz")):
            old_file.unlink()
    atomic_write_text(manifest_path, json.dumps({**identity, "complete": False}, indent=2))
    n_chunks = -(-config.samples_per_object // config.chunk)
    tasks = [(name, i, c) for i, name in enumerate(catalogue.names) for c in range(n_chunks)
             if not _chunk_path(out, name, c).exists()]
    t0 = time.perf_counter()
    if tasks:
        path = worker_path(catalogue.path)
        try:
            with backend.session() as run:
                for k, arrays in run(chunk_arrays, [(path, name, i, c, config, identity["catalogue_hash"])
                                                    for name, i, c in tasks],
                                     desc="capture", unit="chunk", progress=progress):
                    atomic_write(_chunk_path(out, tasks[k][0], tasks[k][2]),
                                 lambda tmp: np.savez(tmp, **arrays))
        finally:
            close_spare_client()   # with one worker the chunks ran here: its client goes with the capture
    seconds = time.perf_counter() - t0
    data = load_capture(out)
    manifest = {**identity, "complete": True, "views": int(len(data["labels"])),
                "missed": int(data["missed"]), "seconds_this_run": round(seconds, 2),
                "chunks_this_run": len(tasks), "data_hash": data["hash"]}
    atomic_write_text(manifest_path, json.dumps(manifest, indent=2))
    return manifest


