"""meshcat helpers: clouds, clusters, text labels, the scene's shapes, the
PR2 and its motion, the collision map and grasps.

    vis = start_viewer()        # once per notebook; then show vis.jupyter_cell()
    show_cloud(vis, cloud)      # each helper clears its own path first
    show_robot(vis, scene.robot)                    # the PR2 from PyBullet's visual shapes
    with Recorder().attach(scene) as recorder:      # record while the physics runs ...
        picker.pick_and_place(...)
    recorder.show(vis)                              # ... and replay it as an animation

The viewer is a meshcat server on this machine (a subprocess, no browser
needed); open `vis.url()` in a browser, or show it inline in JupyterLab with
`vis.jupyter_cell()`. Everything here is plumbing: no algorithm lives here.
"""
from __future__ import annotations

import io

import numpy as np

_VIEWER = None

# Distinct colours for clusters (matplotlib's tab10, then tab20's light half).
CLUSTER_COLOURS = np.array([
    [0.12, 0.47, 0.71], [1.00, 0.50, 0.05], [0.17, 0.63, 0.17], [0.84, 0.15, 0.16],
    [0.58, 0.40, 0.74], [0.55, 0.34, 0.29], [0.89, 0.47, 0.76], [0.50, 0.50, 0.50],
    [0.74, 0.74, 0.13], [0.09, 0.75, 0.81], [0.68, 0.78, 0.91], [1.00, 0.73, 0.47],
    [0.60, 0.87, 0.54], [1.00, 0.60, 0.59], [0.77, 0.69, 0.84], [0.77, 0.61, 0.58],
])


def _die_with_parent():  # pragma: no cover - runs in the child
    """Linux: have the kernel stop the meshcat server when its parent dies,
    even if the parent is killed (as Jupyter kernels are under nbval)."""
    import ctypes
    import signal
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def _start_server():
    """Start meshcat's server as our child; return (process, zmq_url)."""
    import os
    import subprocess
    import sys
    import threading

    from meshcat.servers.zmqserver import match_zmq_url
    proc = subprocess.Popen([sys.executable, "-u", "-m", "meshcat.servers.zmqserver"],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=dict(os.environ),
                            preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None,
                            start_new_session=True)
    line = ""
    while "zmq_url" not in line:
        line = proc.stdout.readline().decode("utf-8").strip()
        if proc.poll() is not None:
            raise RuntimeError(f"the meshcat server exited at start (code {proc.returncode})")
    # Keep reading what it prints, so that a full pipe never blocks it.
    threading.Thread(target=proc.stdout.read, daemon=True).start()
    return proc, match_zmq_url(line)


def start_viewer(new: bool = False):
    """Start (once per process) a meshcat server and return its Visualizer.
    Call again to get the same one; `new=True` starts a fresh server. The
    server stops when this Python process ends."""
    global _VIEWER
    import atexit

    import meshcat
    if _VIEWER is None or new:
        proc, zmq_url = _start_server()
        atexit.register(proc.kill)
        _VIEWER = meshcat.Visualizer(zmq_url=zmq_url)
        _VIEWER.window.server_proc = proc
    return _VIEWER


def clear(vis, path: str = ""):
    """Delete everything under `path` ('' clears the whole scene)."""
    (vis[path] if path else vis).delete()


def _hex(rgb) -> int:
    r, g, b = (int(round(255 * float(c))) for c in rgb[:3])
    return (r << 16) + (g << 8) + b


def show_points(vis, points, colors=None, path: str = "cloud", point_size: float = 0.005,
                max_points: int | None = 200_000, seed: int = 0):
    """Draw (N, 3) points (metres, world frame) with (N, 3) colours in [0, 1]
    (or one colour for all). More than `max_points` are subsampled, seeded."""
    import meshcat.geometry as g
    points = np.asarray(points, dtype=np.float32).reshape(-1, 3)
    if colors is None:
        colors = np.full_like(points, 0.8)
    colors = np.broadcast_to(np.asarray(colors, dtype=np.float32), points.shape)
    if max_points is not None and len(points) > max_points:
        keep = np.random.default_rng(seed).choice(len(points), max_points, replace=False)
        points, colors = points[keep], colors[keep]
    clear(vis, path)
    vis[path].set_object(g.PointCloud(position=points.T, color=np.ascontiguousarray(colors.T),
                                      size=point_size))


def show_cloud(vis, cloud, path: str = "cloud", **kwargs):
    """Draw a `Cloud` (or an Open3D point cloud) in its own colours."""
    if hasattr(cloud, "points") and not isinstance(cloud.points, np.ndarray):  # Open3D
        points = np.asarray(cloud.points)
        colors = np.asarray(cloud.colors) if cloud.has_colors() else None
    else:
        points, colors = cloud.points, cloud.colors
    show_points(vis, points, colors, path=path, **kwargs)


def cluster_colour(i: int) -> np.ndarray:
    return CLUSTER_COLOURS[i % len(CLUSTER_COLOURS)]


def show_clusters(vis, clusters, path: str = "clusters", point_size: float = 0.006):
    """Draw each cluster in its own colour, like PCL's cluster mask.

    `clusters` is a list of (N_i, 3) point arrays (or Clouds), or a pair
    (points (N, 3), labels (N,)) where label -1 means "no cluster" (not drawn).
    """
    if isinstance(clusters, tuple) and len(clusters) == 2:
        points, labels = np.asarray(clusters[0]), np.asarray(clusters[1])
        clusters = [points[labels == k] for k in np.unique(labels[labels >= 0])]
    clear(vis, path)
    for i, c in enumerate(clusters):
        pts = c.points if hasattr(c, "points") else np.asarray(c)
        show_points(vis, pts, cluster_colour(i), path=f"{path}/{i}", point_size=point_size)


def _text_png(text: str, font_px: int = 48, colour=(0, 0, 0), background=(255, 255, 255, 200)) -> bytes:
    from PIL import Image, ImageDraw, ImageFont
    try:
        font = ImageFont.load_default(size=font_px)
    except TypeError:  # Pillow < 10.1
        font = ImageFont.load_default()
    left, top, right, bottom = ImageDraw.Draw(Image.new("RGBA", (1, 1))).textbbox((0, 0), text, font=font)
    pad = font_px // 4
    img = Image.new("RGBA", (right - left + 2 * pad, bottom - top + 2 * pad), background)
    ImageDraw.Draw(img).text((pad - left, pad - top), text, fill=colour, font=font)
    buf = io.BytesIO()
    img.save(buf, format="PNG")
    return buf.getvalue(), img.size


class _Plane:
    """three.js PlaneGeometry (meshcat 0.3 has none): `width` x `height` in
    the object's x-y plane, facing +z."""

    def __new__(cls, width, height):
        import meshcat.geometry as g

        class Plane(g.Geometry):
            def lower(self, object_data):
                return {"uuid": self.uuid, "type": "PlaneGeometry", "width": width, "height": height}
        return Plane()


def show_label(vis, text: str, position, path: str = "labels", height: float = 0.04,
               facing_yaw: float = 0.0):
    """A text label at `position` (3,) metres: a sign `height` m tall, upright,
    facing the robot (from +x towards -x; turn it with `facing_yaw`, rad)."""
    import meshcat.geometry as g
    data, (w, h) = _text_png(text)
    width = height * w / h
    sign = g.Mesh(_Plane(width, height),
                  g.MeshBasicMaterial(map=g.ImageTexture(image=g.PngImage(data)), transparent=True, side=0))
    clear(vis, path)
    vis[path].set_object(sign)
    # The plane's x (the text's right) to the robot's right (-y), its y (up)
    # to +z, its normal to -x: it reads the right way round from the robot.
    c, s_ = np.cos(facing_yaw), np.sin(facing_yaw)
    Rz = np.array([[c, -s_, 0], [s_, c, 0], [0, 0, 1.0]])
    T = np.eye(4)
    T[:3, :3] = Rz @ np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    T[:3, 3] = np.asarray(position, dtype=float)
    vis[path].set_transform(T)


def show_labels(vis, texts, positions, path: str = "labels", lift: float = 0.05, **kwargs):
    """One label per (text, position), `lift` metres above each position."""
    clear(vis, path)
    for i, (text, pos) in enumerate(zip(texts, positions)):
        show_label(vis, text, np.asarray(pos, dtype=float) + [0, 0, lift], path=f"{path}/{i}", **kwargs)


def _set_box(vis, path, size, T, colour, opacity=1.0):
    import meshcat.geometry as g
    vis[path].set_object(g.Box(list(size)), g.MeshLambertMaterial(color=_hex(colour), opacity=opacity))
    vis[path].set_transform(T)


def show_scene(vis, scene, path: str = "scene", opacity: float = 1.0):
    """The scene's tables, drop boxes and objects as meshcat boxes and
    cylinders, at their current PyBullet poses. Mesh objects are drawn as
    their bounding boxes."""
    import meshcat.geometry as g
    import meshcat.transformations as tf
    from .scene import TABLE_COLOUR, TABLE_TOP_THICKNESS, drop_box_panels
    from .transforms import make_transform, rpy_matrix
    clear(vis, path)
    for name, t in scene.world.tables.items():
        T = make_transform(rpy_matrix(0, 0, t.yaw), [*t.centre, t.height - TABLE_TOP_THICKNESS / 2])
        _set_box(vis, f"{path}/tables/{name}", [*t.size, TABLE_TOP_THICKNESS], T, TABLE_COLOUR, opacity)
    for b in scene.world.boxes:
        floor = np.array(b.position) - [0, 0, b.size[2]]  # the position is the opening's centre
        for pname, (size, centre) in drop_box_panels(b).items():
            _set_box(vis, f"{path}/boxes/{b.name}/{pname}", size,
                     tf.translation_matrix(floor + centre), b.colour, opacity)
    for name in scene.labels:
        spec = scene.specs[name]
        colour = spec.texture.colours[0] if spec.texture else (0.9, 0.8, 0.3)
        material = g.MeshLambertMaterial(color=_hex(colour), opacity=opacity)
        if spec.shape == "cylinder":
            geometry = g.Cylinder(spec.height, spec.size[0] / 2)
        else:
            geometry = g.Box(list(spec.size))
        vis[f"{path}/objects/{name}"].set_object(geometry, material)
        vis[f"{path}/objects/{name}"].set_transform(_object_node_transform(scene, name))


def scene_paths(vis) -> list:
    """The paths of the objects the meshcat server holds now (for checks and
    debugging): e.g. ['/meshcat/cloud', '/meshcat/scene/tables/main', ...]."""
    import base64
    import re

    import umsgpack
    html = vis.static_html()
    paths = []
    for blob in re.findall(r'data:application/octet-binary;base64,([A-Za-z0-9+/=]+)', html):
        command = umsgpack.unpackb(base64.b64decode(blob))
        if command.get("type") == "set_object":
            paths.append(command["path"])
    return sorted(paths)


# meshcat's default camera: a three.js PerspectiveCamera with a 75 degree vertical field of view.
CAMERA_FOV_DEG = 75.0
# A light background, so that the dark points of a shadowed table still show.
BACKGROUND = ((0.98, 0.98, 0.98), (0.80, 0.82, 0.85))


def set_view(vis, target=(0.6, 0.0, 0.65), eye=(-0.3, 0.0, 1.45), grid: bool = False):
    """Look from `eye` at `target` (metres, world frame); the default looks at
    the main table from the robot's head. meshcat 0.3's camera always orbits
    the origin, so this shifts the drawing (the path /meshcat) to put
    `target` there; what you draw keeps its world coordinates under it. The
    grid and axes, which would cut through the table there, are hidden
    unless `grid`; the background is made light (`BACKGROUND`, top and bottom)."""
    import meshcat.transformations as tf
    target = np.asarray(target, dtype=float)
    offset = np.asarray(eye, dtype=float) - target
    vis.set_transform(tf.translation_matrix(-target))
    # meshcat's camera sits in a y-up frame under /Cameras/default/rotated.
    vis["/Cameras/default/rotated/<object>"].set_property("position", [offset[0], offset[2], -offset[1]])
    vis["/Grid"].set_property("visible", grid)
    vis["/Axes"].set_property("visible", grid)
    vis["/Background"].set_property("top_color", list(BACKGROUND[0]))
    vis["/Background"].set_property("bottom_color", list(BACKGROUND[1]))


def framing(points, direction=(-0.75, 0.0, 0.66), margin: float = 1.05, aspect: float = 2.0) -> tuple:
    """(target, eye), metres in the world frame, that frame (N, 3) points.

    The eye looks along -`direction` (a world-frame vector from the content
    towards the eye; the default is from behind and above, as the robot's
    head sees the table) at the middle of the points, as near as it can be
    with 99% of them inside the camera's field of view (`CAMERA_FOV_DEG`
    high, `aspect` times as wide as high; a Jupyter output is at least that
    wide); `margin` > 1 leaves a border. The middle and the 99% are taken
    per coordinate between the 1st and 99th percentiles, so a few specks of
    sensor noise do not pull the camera back. Rows with NaN are ignored."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    points = points[np.isfinite(points).all(axis=1)]
    if not len(points):
        raise ValueError("framing needs at least one finite point")
    if len(points) > 20_000:                           # plenty to place a camera
        points = points[np.linspace(0, len(points) - 1, 20_000).astype(int)]
    back = np.asarray(direction, dtype=float)
    back = back / np.linalg.norm(back)                 # from the target towards the eye
    right = np.cross(back, (0.0, 0.0, 1.0))
    right = right / np.linalg.norm(right) if np.linalg.norm(right) > 1e-9 else np.array([0.0, 1.0, 0.0])
    up = np.cross(right, back)
    camera = points @ np.column_stack([right, up, back])          # (N, 3): across, up, towards the eye
    lo, hi = np.percentile(camera, [1, 99], axis=0)
    middle = (lo + hi) / 2
    centred = camera - middle
    tan_v = np.tan(np.radians(CAMERA_FOV_DEG) / 2)
    # A point at depth (d - z) is in view when |y| <= (d - z) tan_v and |x| <= (d - z) aspect tan_v.
    need = centred[:, 2] + np.maximum(np.abs(centred[:, 1]) / tan_v, np.abs(centred[:, 0]) / (aspect * tan_v))
    distance = margin * max(float(np.percentile(need, 99)), 0.1)
    target = middle @ np.vstack([right, up, back])
    return target, target + distance * back


def frame_view(vis, points, direction=(-0.75, 0.0, 0.66), margin: float = 1.05, grid: bool = False):
    """Point the camera at (N, 3) points (metres, world frame) so that they
    fill the view: `framing` chooses the target and the eye, `set_view`
    puts the camera there (`framing` alone gives the two points)."""
    set_view(vis, *framing(points, direction, margin), grid)


# -- the robot, its motion, the collision map and grasps ----------------------------------------------

def _object_node_rotation(spec) -> np.ndarray:
    """(3, 3) rotation of an object's meshcat node (as `show_scene` draws it)
    relative to its PyBullet body frame: the catalogue yaw, and for cylinders
    the turn that stands meshcat's y-axis cylinder up along z."""
    from .transforms import rpy_matrix
    R = rpy_matrix(0, 0, spec.yaw)
    if spec.shape == "cylinder":
        R = R @ rpy_matrix(np.pi / 2, 0, 0)
    return R


def _object_node_transform(scene, name) -> np.ndarray:
    """(4, 4) world transform of object `name`'s meshcat node: at the body's
    centre (PyBullet's base position; the object's origin is the centre of its
    footprint, half its height below), turned by `_object_node_rotation`."""
    import pybullet as pb
    from .transforms import make_transform
    com, quat = pb.getBasePositionAndOrientation(scene.bodies[name], physicsClientId=scene.client)
    R = np.array(pb.getMatrixFromQuaternion(quat)).reshape(3, 3)
    return make_transform(R @ _object_node_rotation(scene.specs[name]), com)


def _pose_matrix(position, quaternion) -> np.ndarray:
    """(4, 4) from a position (3,) and a PyBullet quaternion (x, y, z, w)."""
    import pybullet as pb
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
    import pybullet as pb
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
    import pybullet as pb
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
    """Draw the PR2 (a `workbook.robot.Robot`) from PyBullet's own
    description of its visual shapes, at its current joint positions.

    Each link is a node `path/<link name>` placed at the link frame; its
    shapes are children `path/<link name>/<k>` at their local frames
    (constant), so `update_robot` and `Recorder` only move the link nodes."""
    import meshcat.geometry as g
    from .transforms import rpy_matrix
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
        material = g.MeshLambertMaterial(color=_hex(v["rgba"]), opacity=opacity * v["rgba"][3])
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
        from scipy.spatial.transform import Rotation
        if every < 1:
            raise ValueError("every must be at least 1 physics step")
        self.detach()
        self.scene, self.every, self.steps = scene, int(every), 0
        self.positions, self.quaternions = [], []
        self._links = _drawn_links(scene.robot) if scene.robot is not None else []
        self._objects = list(scene.labels)
        self._object_quats = [Rotation.from_matrix(_object_node_rotation(scene.specs[n])).as_quat().tolist()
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
        import pybullet as pb
        scene = self.scene
        if self._links:
            p_robot, q_robot = _link_poses(scene.robot, [i for _, i in self._links])
        else:
            p_robot, q_robot = np.zeros((0, 3)), np.zeros((0, 4))
        p_obj, q_obj = np.zeros((len(self._objects), 3)), np.zeros((len(self._objects), 4))
        for k, (name, local) in enumerate(zip(self._objects, self._object_quats)):
            com, quat = pb.getBasePositionAndOrientation(scene.bodies[name], physicsClientId=scene.client)
            p_obj[k] = com
            q_obj[k] = pb.multiplyTransforms([0, 0, 0], quat, [0, 0, 0], local)[1]
        self.positions.append(np.vstack([p_robot, p_obj]))
        self.quaternions.append(np.vstack([q_robot, q_obj]))

    @property
    def fps(self) -> float:
        from .scene import TIME_STEP
        return 1.0 / (self.every * TIME_STEP)

    def animation(self, root=None):
        """The recording as a `meshcat.animation.Animation`: one clip per
        node, under `root` (a meshcat Path; default /meshcat, the top
        visualizer's), with position and quaternion tracks keyed at frames
        0, 1, ..."""
        from meshcat.animation import Animation, AnimationClip, AnimationTrack
        from meshcat.path import Path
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
    import meshcat.geometry as g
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
    """Draw an upright bounding box (`workbook.grasps.ObjectBox`: centre (3,),
    axes (2, 2) the long and short horizontal directions, extents (3,) along
    long, short and z; metres) as a translucent box."""
    from .transforms import make_transform
    long_axis, short_axis = (np.array([*a, 0.0]) for a in np.asarray(box.axes, float))
    R = np.column_stack([long_axis, short_axis, np.cross(long_axis, short_axis)])
    clear(vis, path)
    _set_box(vis, path, np.maximum(np.asarray(box.extents, float), 1e-3), make_transform(R, box.centre),
             colour, opacity)


def show_grasp(vis, grasp, path: str = "grasp", colour=(0.1, 0.8, 0.3), opacity: float = 0.9,
               pre_grasp: float = 0.10):
    """Draw a grasp (`workbook.grasps.Grasp`: tool `position` (3,) m and
    `rotation` (3, 3) with columns approach x, closing y, z) as an outline of
    the open gripper: two finger pads `grasp.width` apart across y (where
    they close on the object), the palm behind them, a stem back along the
    approach to the pre-grasp `pre_grasp` metres away, and a triad (x red,
    y green, z blue) at the tool point."""
    import meshcat.geometry as g
    from .robot_model import FINGER_PAD
    from .transforms import make_transform
    T = make_transform(np.asarray(grasp.rotation, float), np.asarray(grasp.position, float))
    length, thickness, height = FINGER_PAD
    half = max(float(grasp.width), 0.0) / 2 + thickness / 2
    parts = {"pad_left": ((length, thickness, height), (0.0, half, 0.0)),
             "pad_right": ((length, thickness, height), (0.0, -half, 0.0)),
             "palm": ((thickness, 2 * half + thickness, height), (-length / 2 - thickness / 2, 0.0, 0.0)),
             "stem": ((pre_grasp, 0.006, 0.006), (-length / 2 - thickness - pre_grasp / 2, 0.0, 0.0))}
    clear(vis, path)
    for name, (size, centre) in parts.items():
        _set_box(vis, f"{path}/{name}", size, T @ make_transform(None, centre), colour, opacity)
    vis[f"{path}/axes"].set_object(g.triad(0.06))
    vis[f"{path}/axes"].set_transform(T)


# -- looking around: cameras and pass-through boxes ------------------------------------------------------

def camera_frustum(world_from_camera, intrinsics, depth: float = 0.3) -> np.ndarray:
    """(16, 3) metres, world frame: the end points of the 8 segments that
    outline a camera's view, the optical centre to the 4 image corners and
    the rectangle they make `depth` metres along the optical axis.
    `world_from_camera` (4, 4) is the optical frame (x right, y down, z
    forward, as `workbook.camera` makes it); `intrinsics` gives the image
    size and field of view."""
    T = np.asarray(world_from_camera, dtype=float)
    half_w = depth * (intrinsics.width / 2) / intrinsics.fx
    half_h = depth * (intrinsics.height / 2) / intrinsics.fy
    corners = np.array([[-half_w, -half_h, depth], [half_w, -half_h, depth],
                        [half_w, half_h, depth], [-half_w, half_h, depth]])
    corners = corners @ T[:3, :3].T + T[:3, 3]
    apex = T[:3, 3]
    segments = []
    for k in range(4):
        segments += [apex, corners[k], corners[k], corners[(k + 1) % 4]]
    return np.array(segments)


def show_camera(vis, world_from_camera, intrinsics, path: str = "camera", depth: float = 0.3,
                colour=(0.1, 0.1, 0.1)):
    """Draw a camera's pose as the outline of its view (`camera_frustum`):
    lines from the optical centre to a rectangle `depth` metres ahead, in
    one RGB `colour` in [0, 1]. Pass a frame's `world_from_camera` and
    `intrinsics` (e.g. a `survey.View`'s frame)."""
    import meshcat.geometry as g
    points = camera_frustum(world_from_camera, intrinsics, depth).astype(np.float32)
    colours = np.broadcast_to(np.asarray(colour, np.float32)[:3], points.shape)
    clear(vis, path)
    vis[path].set_object(g.LineSegments(g.PointsGeometry(points.T, np.ascontiguousarray(colours.T)),
                                        g.LineBasicMaterial(vertexColors=True)))


def show_pass_through(vis, params, path: str = "pass_through", colour=(0.2, 0.5, 0.9), opacity: float = 0.15):
    """Draw the pass-through box of `params` (a PerceptionParams: pass_x,
    pass_y, pass_z, each (low, high) metres, world frame) as a translucent
    box: what perception keeps is what lies inside it."""
    import meshcat.transformations as tf
    low = np.array([params.pass_x[0], params.pass_y[0], params.pass_z[0]], dtype=float)
    high = np.array([params.pass_x[1], params.pass_y[1], params.pass_z[1]], dtype=float)
    clear(vis, path)
    _set_box(vis, path, np.maximum(high - low, 1e-3), tf.translation_matrix((low + high) / 2), colour, opacity)
