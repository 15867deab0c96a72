"""meshcat helpers for the robot: the PR2 drawn from PyBullet's visual
shapes and moved live, a `Recorder` that replays its motion as an animation,
the collision map as voxels, and grasps and the boxes they are planned on.

    show_robot(vis, scene.robot)                    # the PR2 from PyBullet's visual shapes
    with Recorder().attach(scene) as recorder:      # record while the physics runs ...
        picker.pick_and_place(...)
    recorder.show(vis)                              # ... and replay it as an animation

`vis` is the viewer `workbook.view.start_viewer()` returns. Plumbing only.
"""
from __future__ import annotations

import meshcat.geometry as g
import numpy as np
import pybullet as pb
from meshcat.animation import Animation, AnimationClip, AnimationTrack
from meshcat.path import Path
from scipy.spatial.transform import Rotation

from ..base import WorkbookError
from ._palette import cluster_colour
from ..world import FINGER_PAD
from ..sim import TIME_STEP
from ..geometry import make_transform, rpy_matrix
from ._viewer import clear, draw_box, hex_colour, object_centre, object_node_rotation


def _pose_matrix(position, quaternion) -> np.ndarray:
    """(4, 4) from a position (3,) and a PyBullet quaternion (x, y, z, w)."""
    T = np.eye(4)
    T[:3, :3] = np.array(pb.getMatrixFromQuaternion(list(quaternion))).reshape(3, 3)
    T[:3, 3] = position
    return T


def robot_visuals(robot) -> list:
    """The robot's visual shapes as PyBullet describes them
    (`getVisualShapeData`), one dict per shape: `link` (name), `index`
    (PyBullet link index, -1 for the base), `kind` ('box', 'cylinder' or
    'sphere'), `size` (box: (3,) edges; cylinder: (length, radius); sphere:
    (radius,); metres), `local` (4, 4) the shape's frame in the link frame
    (a cylinder's axis is the frame's z, as in PyBullet), `rgba` (4,).
    Meshes and other shape types are left out (the workbook's PR2 has none).

    The local frame is relative to the link frame (the URDF's), not to the
    link's centre of mass: with this PyBullet (3.2.7) and `data/pr2.urdf`,
    link frame + local frame reproduces `getAABB` of every link, and the
    centre of mass does not (tests/test_viewer.py checks it)."""
    names = {i: n for n, i in robot.links.items()}
    kinds = {pb.GEOM_BOX: "box", pb.GEOM_CYLINDER: "cylinder", pb.GEOM_SPHERE: "sphere"}
    out = []
    for shape in pb.getVisualShapeData(robot.body, physicsClientId=robot.client):
        index, geom, dims = shape[1], shape[2], shape[3]
        if geom not in kinds:
            continue
        kind = kinds[geom]
        size = {"box": dims[:3], "cylinder": dims[:2], "sphere": dims[:1]}[kind]
        out.append({"link": names.get(index, "base"), "index": index, "kind": kind,
                    "size": tuple(float(v) for v in size), "local": _pose_matrix(shape[5], shape[6]),
                    "rgba": tuple(float(v) for v in shape[7])})
    return out


def _drawn_links(robot) -> list:
    """[(link name, PyBullet index)] of the links that have visual shapes, in index order."""
    return sorted({(v["link"], v["index"]) for v in robot_visuals(robot)}, key=lambda x: x[1])


def _link_poses(robot, links) -> tuple:
    """World poses of `links` (PyBullet indices; -1 is the base) as
    (positions (L, 3), quaternions (L, 4) x, y, z, w) of their link frames."""
    positions, quats = np.zeros((len(links), 3)), np.zeros((len(links), 4))
    movers = [i for i in links if i >= 0]
    states = dict(zip(movers, pb.getLinkStates(robot.body, movers, computeForwardKinematics=True,
                                               physicsClientId=robot.client))) if movers else {}
    for k, i in enumerate(links):
        if i >= 0:
            positions[k], quats[k] = states[i][4], states[i][5]
        else:
            # The base: PyBullet reports its centre of mass; undo the inertial offset.
            com, q = pb.getBasePositionAndOrientation(robot.body, physicsClientId=robot.client)
            local = pb.getDynamicsInfo(robot.body, -1, physicsClientId=robot.client)[3:5]
            inv_p, inv_q = pb.invertTransform(*local)
            positions[k], quats[k] = pb.multiplyTransforms(com, q, inv_p, inv_q)
    return positions, quats


def robot_link_transforms(robot) -> dict:
    """link name -> (4, 4) world transform of the link frame, for every link
    `show_robot` draws (from `getLinkState(..., computeForwardKinematics=True)`)."""
    links = _drawn_links(robot)
    positions, quats = _link_poses(robot, [i for _, i in links])
    return {name: _pose_matrix(p, q) for (name, _), p, q in zip(links, positions, quats)}


def show_robot(vis, robot, path: str = "robot", opacity: float = 1.0):
    """Draw the PR2 (a `workbook.sim.Robot`) from PyBullet's own
    description of its visual shapes, at its current joint positions.

    Each link is a node `path/<link name>` placed at the link frame; its
    shapes are children `path/<link name>/<k>` at their local frames
    (constant), so `update_robot` and `Recorder` only move the link nodes."""
    clear(vis, path)
    counts: dict = {}
    for v in robot_visuals(robot):
        k = counts.get(v["link"], 0)
        counts[v["link"]] = k + 1
        local = v["local"]
        if v["kind"] == "box":
            geometry = g.Box(list(v["size"]))
        elif v["kind"] == "cylinder":
            length, radius = v["size"]
            geometry = g.Cylinder(length, radius)
            # meshcat's cylinders run along their y axis, PyBullet's along z.
            local = local @ _as4(rpy_matrix(np.pi / 2, 0, 0))
        else:
            geometry = g.Sphere(v["size"][0])
        material = g.MeshLambertMaterial(color=hex_colour(v["rgba"]), opacity=opacity * v["rgba"][3])
        vis[f"{path}/{v['link']}/{k}"].set_object(geometry, material)
        vis[f"{path}/{v['link']}/{k}"].set_transform(local)
    update_robot(vis, robot, path)


def _as4(R) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    return T


def update_robot(vis, robot, path: str = "robot"):
    """Move the links drawn by `show_robot` to the robot's current pose (only
    transforms are sent: fast enough to mirror the simulation live)."""
    for name, T in robot_link_transforms(robot).items():
        vis[f"{path}/{name}"].set_transform(T)


class Recorder:
    """Records the robot's links and the objects while the physics runs, for
    a meshcat animation that replays them.

        recorder = Recorder().attach(scene, every=8)    # a hook on scene.hooks
        picker.pick_and_place(...)                      # anything that steps the physics
        recorder.detach()
        show_scene(vis, scene); show_robot(vis, scene.robot)
        recorder.show(vis)                              # plays in the browser

    or `with Recorder().attach(scene): ...`, which detaches on leaving.

    Frame k holds the poses after k * `every` physics steps (frame 0: when
    attached). The animation moves the nodes `show_robot` draws under
    `robot_path` and the objects `show_scene` draws under
    `scene_path/objects/<name>`, and plays at 1 / (every * TIME_STEP) frames
    per second: in simulated time (30 fps for every = 8).
    """

    def __init__(self, robot_path: str = "robot", scene_path: str = "scene"):
        self.robot_path, self.scene_path = robot_path, scene_path
        self.scene = None
        self.every = 8
        self.steps = 0
        self.paths: list = []
        self.positions: list = []   # one (P, 3) array per frame, metres
        self.quaternions: list = []  # one (P, 4) array per frame, x, y, z, w

    @property
    def frames(self) -> int:
        return len(self.positions)

    def attach(self, scene, every: int = 8) -> "Recorder":
        """Start recording `scene` (its robot and its objects) every `every`
        physics steps; records frame 0 at once. Returns the recorder."""
        if every < 1:
            raise WorkbookError(f"expected at least 1 physics step, got {every!r}", field="every")
        self.detach()
        self.scene, self.every, self.steps = scene, int(every), 0
        self.positions, self.quaternions = [], []
        self._links = _drawn_links(scene.robot) if scene.robot is not None else []
        self._objects = list(scene.labels)
        self._object_quats = [Rotation.from_matrix(object_node_rotation(scene.specs[n])).as_quat().tolist()
                              for n in self._objects]
        self.paths = ([f"{self.robot_path}/{name}" for name, _ in self._links]
                      + [f"{self.scene_path}/objects/{n}" for n in self._objects])
        scene.hooks.append(self._hook)
        self.record()
        return self

    def detach(self):
        """Stop recording (removes the hook; the frames are kept)."""
        if self.scene is not None and self._hook in self.scene.hooks:
            self.scene.hooks.remove(self._hook)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.detach()

    def _hook(self):
        self.steps += 1
        if self.steps % self.every == 0:
            self.record()

    def record(self):
        """Append one frame: the poses now."""
        scene = self.scene
        if self._links:
            p_robot, q_robot = _link_poses(scene.robot, [i for _, i in self._links])
        else:
            p_robot, q_robot = np.zeros((0, 3)), np.zeros((0, 4))
        p_obj, q_obj = np.zeros((len(self._objects), 3)), np.zeros((len(self._objects), 4))
        for k, (name, local) in enumerate(zip(self._objects, self._object_quats)):
            p_obj[k], quat = object_centre(scene, name)
            q_obj[k] = pb.multiplyTransforms([0, 0, 0], quat, [0, 0, 0], local)[1]
        self.positions.append(np.vstack([p_robot, p_obj]))
        self.quaternions.append(np.vstack([q_robot, q_obj]))

    @property
    def fps(self) -> float:
        return 1.0 / (self.every * TIME_STEP)

    def animation(self, root=None):
        """The recording as a `meshcat.animation.Animation`: one clip per
        node, under `root` (a meshcat Path; default /meshcat, the top
        visualizer's), with position and quaternion tracks keyed at frames
        0, 1, ..."""
        root = Path(("meshcat",)) if root is None else root
        anim = Animation(default_framerate=self.fps)
        if not self.positions:
            return anim
        P, Q = np.stack(self.positions), np.stack(self.quaternions)   # (F, paths, 3), (F, paths, 4)
        frames = list(range(len(P)))
        for k, path in enumerate(self.paths):
            clip = AnimationClip(fps=self.fps)
            clip.tracks["position"] = AnimationTrack("position", "vector3", frames, P[:, k].tolist())
            clip.tracks["quaternion"] = AnimationTrack("quaternion", "quaternion", frames, Q[:, k].tolist())
            anim.clips[root.append(path)] = clip
        return anim

    def show(self, vis, play: bool = True, repetitions: int = 1):
        """Send the animation to the viewer (draw the robot and the scene
        first); meshcat's Animations panel (open Controls) replays it."""
        vis.set_animation(self.animation(vis.path), play=play, repetitions=repetitions)


# -- the collision map and grasps ---------------------------------------------------------------

def voxel_mesh(centres, size: float):
    """A single triangle mesh of cubes: `centres` (M, 3) metres, each cube of
    edge `size` metres. Returns (vertices (24 M, 3) float32, faces (12 M, 3)
    uint32): four vertices of its own per cube face (so that the viewer's
    computed normals are flat), two triangles per face, wound
    counter-clockwise seen from outside. Vectorised, no loop over cubes."""
    centres = np.asarray(centres, dtype=np.float64).reshape(-1, 3)
    corners, tris = [], []
    for axis in range(3):
        for sign in (1.0, -1.0):
            n = np.eye(3)[axis] * sign
            u, v = np.eye(3)[(axis + 1) % 3], np.eye(3)[(axis + 2) % 3]
            if sign < 0:
                u, v = v, u                       # keep u x v = n: outward, counter-clockwise
            base = len(corners)
            corners += [n - u - v, n + u - v, n + u + v, n - u + v]
            tris += [[base, base + 1, base + 2], [base, base + 2, base + 3]]
    corners, tris = np.array(corners) * (size / 2), np.array(tris, dtype=np.uint32)   # (24, 3), (12, 3)
    vertices = (centres[:, None, :] + corners[None]).reshape(-1, 3).astype(np.float32)
    faces = (tris[None] + (24 * np.arange(len(centres), dtype=np.uint32))[:, None, None]).reshape(-1, 3)
    return vertices, faces


def show_voxels(vis, centres, size: float, path: str = "map", colour=(0.55, 0.6, 0.7), opacity: float = 0.5):
    """Draw voxels (a collision map) as cubes, all in one merged triangle
    mesh (`voxel_mesh`): thousands stay fast.

    `centres` is (M, 3) metres (world frame), or a dict name -> (M_i, 3) such
    as `Planner.map_voxels`; `size` is the edge in metres. `colour` is one RGB
    in [0, 1] or (M, 3) per voxel; with a dict it may also be a dict name ->
    RGB. With a dict, entries named 'cluster:k' that `colour` does not name
    take cluster colour k (as `show_clusters` draws them), the others
    `colour` (default grey). `opacity` in [0, 1]."""
    if isinstance(centres, dict):
        names = [n for n in centres if len(centres[n])]
        given = colour if isinstance(colour, dict) else {}
        per = []
        for n in names:
            if n in given:
                c = given[n]
            elif n.startswith("cluster:") and n.split(":", 1)[1].isdigit():
                c = cluster_colour(int(n.split(":", 1)[1]))
            else:
                c = (0.55, 0.6, 0.7) if isinstance(colour, dict) else colour
            per.append(np.broadcast_to(np.asarray(c, float)[:3], (len(centres[n]), 3)))
        points = np.concatenate([np.asarray(centres[n], float).reshape(-1, 3) for n in names]) if names \
            else np.zeros((0, 3))
        colours = np.concatenate(per) if per else np.zeros((0, 3))
    else:
        points = np.asarray(centres, float).reshape(-1, 3)
        colours = np.broadcast_to(np.asarray(colour, float), points.shape) if np.ndim(colour) > 1 \
            else np.broadcast_to(np.asarray(colour, float)[:3], points.shape)
    clear(vis, path)
    if len(points) == 0:
        return
    vertices, faces = voxel_mesh(points, size)
    vertex_colours = np.repeat(np.asarray(colours, np.float32), 24, axis=0)
    vis[path].set_object(g.TriangularMeshGeometry(vertices, faces, color=vertex_colours),
                         g.MeshLambertMaterial(vertexColors=True, opacity=opacity))


def show_object_box(vis, box, path: str = "box", colour=(1.0, 0.85, 0.1), opacity: float = 0.35):
    """Draw an upright bounding box (`workbook.manipulation.ObjectBox`: centre (3,),
    axes (2, 2) the long and short horizontal directions, extents (3,) along
    long, short and z; metres) as a translucent box."""
    long_axis, short_axis = (np.array([*a, 0.0]) for a in np.asarray(box.axes, float))
    R = np.column_stack([long_axis, short_axis, np.cross(long_axis, short_axis)])
    clear(vis, path)
    draw_box(vis, path, np.maximum(np.asarray(box.extents, float), 1e-3), make_transform(R, box.centre),
             colour, opacity)


def show_grasp(vis, grasp, path: str = "grasp", colour=(0.1, 0.8, 0.3), opacity: float = 0.9,
               pre_grasp: float = 0.10):
    """Draw a grasp (`workbook.manipulation.Grasp`: tool `position` (3,) m and
    `rotation` (3, 3) with columns approach x, closing y, z) as an outline of
    the open gripper: two finger pads `grasp.width` apart across y (where
    they close on the object), the palm behind them, a stem back along the
    approach to the pre-grasp `pre_grasp` metres away, and a triad (x red,
    y green, z blue) at the tool point."""
    T = make_transform(np.asarray(grasp.rotation, float), np.asarray(grasp.position, float))
    length, thickness, height = FINGER_PAD
    half = max(float(grasp.width), 0.0) / 2 + thickness / 2
    parts = {"pad_left": ((length, thickness, height), (0.0, half, 0.0)),
             "pad_right": ((length, thickness, height), (0.0, -half, 0.0)),
             "palm": ((thickness, 2 * half + thickness, height), (-length / 2 - thickness / 2, 0.0, 0.0)),
             "stem": ((pre_grasp, 0.006, 0.006), (-length / 2 - thickness - pre_grasp / 2, 0.0, 0.0))}
    clear(vis, path)
    for name, (size, centre) in parts.items():
        draw_box(vis, f"{path}/{name}", size, T @ make_transform(None, centre), colour, opacity)
    vis[f"{path}/axes"].set_object(g.triad(0.06))
    vis[f"{path}/axes"].set_transform(T)
