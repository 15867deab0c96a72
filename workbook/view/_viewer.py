"""meshcat helpers: clouds, clusters, text labels, the scene's shapes, a
camera's view and the pass-through box (the PR2, its motion, the collision
map and grasps: `workbook.view`).

    vis = start_viewer()        # the notebook holds it; then show vis.jupyter_cell()
    show_cloud(vis, cloud)      # each helper clears its own path first
    show_scene(vis, scene)      # the tables, drop boxes and objects

The viewer is a meshcat server on this machine (a subprocess, no browser
needed); open `vis.url()` in a browser, or show it inline in JupyterLab with
`vis.jupyter_cell()`. Everything here is plumbing: no algorithm lives here.
"""
from __future__ import annotations

import atexit
import base64
import ctypes
import io
import os
import re
import signal
import subprocess
import sys
import threading

import meshcat
import meshcat.geometry as g
import meshcat.transformations as tf
import numpy as np
import pybullet as pb
import umsgpack
from meshcat.servers.zmqserver import match_zmq_url
from PIL import Image, ImageDraw, ImageFont

from ..base import WorkbookError
from ._palette import cluster_colour
from ..sim import TABLE_COLOUR, TABLE_TOP_THICKNESS, drop_box_panels
from ..geometry import make_transform, rpy_matrix


def _die_with_parent():  # pragma: no cover - runs in the child
    """Linux: have the kernel stop the meshcat server when its parent dies,
    even if the parent is killed (as Jupyter kernels are under nbval)."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def _start_server():
    """Start meshcat's server as our child; return (process, zmq_url)."""

    proc = subprocess.Popen([sys.executable, "-u", "-m", "meshcat.servers.zmqserver"],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=dict(os.environ),
                            preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None,
                            start_new_session=True)
    line = ""
    while "zmq_url" not in line:
        line = proc.stdout.readline().decode("utf-8").strip()
        if proc.poll() is not None:
            raise WorkbookError(f"the meshcat server exited at start (code {proc.returncode})")
    # Keep reading what it prints, so that a full pipe never blocks it.
    threading.Thread(target=proc.stdout.read, daemon=True).start()
    return proc, match_zmq_url(line)


def start_viewer():
    """Start a meshcat server and return a new `meshcat.Visualizer` on it:
    the notebook holds it (`vis = start_viewer()`) and passes it to every
    helper. Each call starts its own server, which stops when this Python
    process ends (or when `vis.window.server_proc` is killed)."""
    proc, zmq_url = _start_server()
    atexit.register(proc.kill)
    vis = meshcat.Visualizer(zmq_url=zmq_url)
    vis.window.server_proc = proc
    return vis


def clear(vis, path: str = ""):
    """Delete everything under `path` ('' clears the whole scene)."""
    (vis[path] if path else vis).delete()


def hex_colour(rgb) -> int:
    """An RGB in [0, 1] (the first three values of `rgb`) as the number 0xRRGGBB."""
    r, g, b = (int(round(255 * float(c))) for c in rgb[:3])
    return (r << 16) + (g << 8) + b


def show_points(vis, points, colors=None, path: str = "cloud", point_size: float = 0.005,
                max_points: int | None = 200_000, seed: int = 0):
    """Draw (N, 3) points (metres, world frame) with (N, 3) colours in [0, 1]
    (or one colour for all). More than `max_points` are subsampled, seeded."""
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


class PlaneGeometry(g.Geometry):
    """three.js PlaneGeometry (meshcat 0.3 has none): `width` x `height`
    metres in the object's x-y plane, facing +z."""

    def __init__(self, width: float, height: float):
        super().__init__()
        self.width, self.height = width, height

    def lower(self, object_data):
        return {"uuid": self.uuid, "type": "PlaneGeometry", "width": self.width, "height": self.height}


def show_label(vis, text: str, position, path: str = "labels", height: float = 0.04,
               facing_yaw: float = 0.0):
    """A text label at `position` (3,) metres: a sign `height` m tall, upright,
    facing the robot (from +x towards -x; turn it with `facing_yaw`, rad)."""
    data, (w, h) = _text_png(text)
    width = height * w / h
    sign = g.Mesh(PlaneGeometry(width, height),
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


def draw_box(vis, path, size, T, colour, opacity=1.0):
    """A box of edges `size` (3,) metres at the (4, 4) pose `T` (world frame)
    at `path`, in one RGB `colour` in [0, 1]."""
    vis[path].set_object(g.Box(list(size)), g.MeshLambertMaterial(color=hex_colour(colour), opacity=opacity))
    vis[path].set_transform(T)


def object_node_rotation(spec) -> np.ndarray:
    """(3, 3) rotation of an object's meshcat node (as `show_scene` draws it)
    relative to its PyBullet body frame: the catalogue yaw, and for cylinders
    the turn that stands meshcat's y-axis cylinder up along z."""
    R = rpy_matrix(0, 0, spec.yaw)
    if spec.shape == "cylinder":
        R = R @ rpy_matrix(np.pi / 2, 0, 0)
    return R


def object_centre(scene, name) -> tuple:
    """(position (3,), quaternion (x, y, z, w)), world frame, of the middle
    of object `name`'s shape (its bounding box): half its height above its
    origin (the centre of its footprint). PyBullet's base position is the
    centre of mass, which an imported object may have elsewhere
    (`centre_of_mass`), so it is not used as the middle."""
    origin, quat = scene.object_pose(name)
    R = np.array(pb.getMatrixFromQuaternion(quat)).reshape(3, 3)
    return origin + R @ [0.0, 0.0, scene.specs[name].height / 2], quat


def object_node_transform(scene, name) -> np.ndarray:
    """(4, 4) world transform of object `name`'s meshcat node: at the middle
    of its shape (`object_centre`), turned by `object_node_rotation`."""
    centre, quat = object_centre(scene, name)
    R = np.array(pb.getMatrixFromQuaternion(quat)).reshape(3, 3)
    return make_transform(R @ object_node_rotation(scene.specs[name]), centre)


def show_scene(vis, scene, path: str = "scene", opacity: float = 1.0):
    """The scene's tables, drop boxes and objects as meshcat boxes and
    cylinders, at their current PyBullet poses. Mesh objects are drawn as
    their bounding boxes."""
    clear(vis, path)
    for name, t in scene.world.tables.items():
        T = make_transform(rpy_matrix(0, 0, t.yaw), [*t.centre, t.height - TABLE_TOP_THICKNESS / 2])
        draw_box(vis, f"{path}/tables/{name}", [*t.size, TABLE_TOP_THICKNESS], T, TABLE_COLOUR, opacity)
    for b in scene.world.boxes:
        floor = np.array(b.position) - [0, 0, b.size[2]]  # the position is the opening's centre
        for pname, (size, centre) in drop_box_panels(b).items():
            draw_box(vis, f"{path}/boxes/{b.name}/{pname}", size,
                     tf.translation_matrix(floor + centre), b.colour, opacity)
    for name in scene.labels:
        spec = scene.specs[name]
        colour = spec.texture.colours[0] if spec.texture else (0.9, 0.8, 0.3)
        material = g.MeshLambertMaterial(color=hex_colour(colour), opacity=opacity)
        if spec.shape == "cylinder":
            geometry = g.Cylinder(spec.height, spec.size[0] / 2)
        elif spec.shape == "sphere":
            geometry = g.Sphere(spec.size[0] / 2)
        else:
            geometry = g.Box(list(spec.size))
        vis[f"{path}/objects/{name}"].set_object(geometry, material)
        vis[f"{path}/objects/{name}"].set_transform(object_node_transform(scene, name))


def scene_paths(vis) -> list:
    """The paths of the objects the meshcat server holds now (for checks and
    debugging): e.g. ['/meshcat/cloud', '/meshcat/scene/tables/main', ...]."""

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
        raise WorkbookError("framing needs at least one finite point", field="points")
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


# -- looking around: cameras and pass-through boxes ------------------------------------------------------

def camera_frustum(world_from_camera, intrinsics, depth: float = 0.3) -> np.ndarray:
    """(16, 3) metres, world frame: the end points of the 8 segments that
    outline a camera's view, the optical centre to the 4 image corners and
    the rectangle they make `depth` metres along the optical axis.
    `world_from_camera` (4, 4) is the optical frame (x right, y down, z
    forward, as `workbook.sim` makes it); `intrinsics` gives the image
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
    points = camera_frustum(world_from_camera, intrinsics, depth).astype(np.float32)
    colours = np.broadcast_to(np.asarray(colour, np.float32)[:3], points.shape)
    clear(vis, path)
    vis[path].set_object(g.LineSegments(g.PointsGeometry(points.T, np.ascontiguousarray(colours.T)),
                                        g.LineBasicMaterial(vertexColors=True)))


def show_pass_through(vis, params, path: str = "pass_through", colour=(0.2, 0.5, 0.9), opacity: float = 0.15):
    """Draw the pass-through box of `params` (a PerceptionParams: pass_x,
    pass_y, pass_z, each (low, high) metres, world frame) as a translucent
    box: what perception keeps is what lies inside it."""
    low = np.array([params.pass_x[0], params.pass_y[0], params.pass_z[0]], dtype=float)
    high = np.array([params.pass_x[1], params.pass_y[1], params.pass_z[1]], dtype=float)
    clear(vis, path)
    draw_box(vis, path, np.maximum(high - low, 1e-3), tf.translation_matrix((low + high) / 2), colour, opacity)
