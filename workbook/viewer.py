"""meshcat helpers: clouds, clusters, text labels and the scene's shapes.

    vis = start_viewer()        # once per notebook; then show vis.jupyter_cell()
    show_cloud(vis, cloud)      # each helper clears its own path first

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
        origin, quat = scene.object_pose(name)
        from scipy.spatial.transform import Rotation
        R = Rotation.from_quat(quat).as_matrix() @ rpy_matrix(0, 0, spec.yaw)
        T = make_transform(R, origin + R @ [0, 0, spec.height / 2])
        colour = spec.texture.colours[0] if spec.texture else (0.9, 0.8, 0.3)
        if spec.shape == "cylinder":
            # meshcat's cylinders run along their y axis; stand them up.
            vis[f"{path}/objects/{name}"].set_object(
                g.Cylinder(spec.height, spec.size[0] / 2),
                g.MeshLambertMaterial(color=_hex(colour), opacity=opacity))
            vis[f"{path}/objects/{name}"].set_transform(T @ tf.rotation_matrix(np.pi / 2, [1, 0, 0]))
        else:
            _set_box(vis, f"{path}/objects/{name}", spec.size, T, colour, opacity)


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


def set_view(vis, target=(0.6, 0.0, 0.65), eye=(-0.3, 0.0, 1.45), grid: bool = False):
    """Look from `eye` at `target` (metres, world frame); the default looks at
    the main table from the robot's head. meshcat 0.3's camera always orbits
    the origin, so this shifts the drawing (the path /meshcat) to put
    `target` there; what you draw keeps its world coordinates under it. The
    grid and axes, which would cut through the table there, are hidden
    unless `grid`."""
    import meshcat.transformations as tf
    target = np.asarray(target, dtype=float)
    offset = np.asarray(eye, dtype=float) - target
    vis.set_transform(tf.translation_matrix(-target))
    # meshcat's camera sits in a y-up frame under /Cameras/default/rotated.
    vis["/Cameras/default/rotated/<object>"].set_property("position", [offset[0], offset[2], -offset[1]])
    vis["/Grid"].set_property("visible", grid)
    vis["/Axes"].set_property("visible", grid)
