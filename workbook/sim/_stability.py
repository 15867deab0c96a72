"""Whether each object stands: settled alone on the table, its tilt measured.

A scanned mesh that collides as its convex hull can rest on a rough
underside and tip over; `settle_catalogue` drops each catalogue object,
alone, upright in its rest orientation (roll = pitch = 0) onto the main
table of world 1, runs the physics for SETTLE_STEPS steps and reports how
far it turned from upright. `check_stands` refuses a catalogue with an
object that tilts more than MAX_TILT_DEGREES, naming the fix: a box (or
cylinder) collision shape. Results are cached by `catalogue_hash`, so a
command that loads the same catalogue twice settles it once.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as pb

from ..world import Catalogue, catalogue_hash, Placement, load_world
from ._collision import fitted_box
from ..base import WorkbookError
from ._scene import build_scene

MAX_TILT_DEGREES = 5.0    # more than this from upright, alone on the table: refused
SETTLE_STEPS = 480        # physics steps of scene.TIME_STEP (2 simulated seconds)
DROP = 0.002              # metres above the table top the object starts
SPOT = (0.6, 0.0)         # x, y (metres, world frame) on world 1's main table
_SETTLED: dict = {}       # catalogue_hash -> {name: Settled}


@dataclass(frozen=True)
class Settled:
    """How one object came to rest alone on the table: `tilt` (degrees
    between its z axis and the world's), `drift` (metres its origin moved
    across the table) and `stands` (tilt <= MAX_TILT_DEGREES)."""

    name: str
    tilt: float
    drift: float
    stands: bool

    def as_dict(self) -> dict:
        return {"tilt_degrees": round(self.tilt, 2), "drift_m": round(self.drift, 4), "stands": self.stands}


def tilt_degrees(quaternion) -> float:
    """Degrees between the z axis of a body turned by `quaternion` (x, y, z,
    w; PyBullet's order) and the world's z axis: 0 upright, whatever the yaw."""
    R = np.array(pb.getMatrixFromQuaternion(quaternion)).reshape(3, 3)
    return float(np.degrees(np.arccos(np.clip(R[2, 2], -1.0, 1.0))))


def settle_alone(catalogue: Catalogue, name: str, steps: int = SETTLE_STEPS) -> Settled:
    """Drop object `name` upright onto world 1's main table, with nothing
    else there (no robot), and step the physics `steps` times."""
    world = load_world(1)
    top = world.tables["main"].height
    world.objects = [Placement(name, (SPOT[0], SPOT[1], top + DROP, 0.0, 0.0, 0.0))]
    world.name = "settle"
    with build_scene(world, catalogue, settle=0.0, robot=False) as scene:
        scene.step_n(steps)
        origin, quat = scene.object_pose(name)
    tilt = tilt_degrees(quat)
    drift = float(np.hypot(origin[0] - SPOT[0], origin[1] - SPOT[1]))
    return Settled(name, tilt, drift, tilt <= MAX_TILT_DEGREES)


def settle_catalogue(catalogue: Catalogue, steps: int = SETTLE_STEPS) -> dict:
    """name -> Settled for every object, each settled alone; cached by the
    catalogue's hash (and `steps`)."""
    key = (catalogue_hash(catalogue), steps)
    if key not in _SETTLED:
        _SETTLED[key] = {spec.name: settle_alone(catalogue, spec.name, steps) for spec in catalogue}
    return _SETTLED[key]


def box_fix(spec) -> str:
    """The catalogue line that gives `spec` a box collision of its own size:
    for a mesh the box fitted to its vertices (`collision.fitted_box`)."""
    if spec.shape != "mesh":
        return f"collision: {{box: {{size: [{', '.join(f'{s:.3f}' for s in spec.size)}]}}}}"
    box = fitted_box(spec)["box"]
    size, pose = (", ".join(f"{v:.3f}" for v in box[k]) for k in ("size", "pose"))
    return f"collision: {{box: {{size: [{size}], pose: [{pose}]}}}}"


def check_stands(catalogue: Catalogue, steps: int = SETTLE_STEPS) -> dict:
    """Settle every object (see `settle_catalogue`) and raise WorkbookError,
    naming the first object that tips, its tilt and the fix, if any tilts
    more than MAX_TILT_DEGREES. Returns name -> Settled."""
    settled = settle_catalogue(catalogue, steps)
    for name, result in settled.items():
        if not result.stands:
            spec = catalogue[name]
            shape = f"its {spec.collision.kind} collision" if spec.shape == "mesh" else f"a {spec.shape}"
            raise WorkbookError(f"{name} does not stand: alone on the table it tips {result.tilt:.1f} degrees from "
                                f"upright (at most {MAX_TILT_DEGREES:g} allowed) as {shape}; give it a flat base, "
                                f"e.g. {box_fix(spec)}", file=catalogue.path, field=f"objects.{name}.collision")
    return settled
