"""The simulated RGB-D camera: render, add sensor noise, back-project.

Frames used here:

* camera optical frame: x to the right of the image, y down it, z along the
  viewing direction (metres);
* world frame: z up, x forward from the robot, y to its left.

`Camera.render()` returns a `Frame` (colour image, metric depth image with
noise, ground-truth label image); `frame_to_cloud()` turns it into a
world-frame `Cloud`. The pinhole model: a pixel (u, v) with depth z sees the
point ((u - cx) z / fx, (v - cy) z / fy, z) in the camera frame.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import pybullet as pb
from threadpoolctl import ThreadpoolController

from ..geometry import BACKGROUND, NOISE, Cloud, apply, make_transform
from ..base import WorkbookError
from ..world import CameraSpec

RENDER_NEAR = 0.05  # the renderer's clipping planes, metres (depth is cut to spec.near..far later)


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics with square pixels, for the renderer's image.

    `width`, `height` in pixels, `hfov` the horizontal field of view in rad.
    Pixel (u, v) is column u, row v, both integer indices from 0.
    """

    width: int = 640
    height: int = 480
    hfov: float = 1.5

    def __post_init__(self):
        if not (isinstance(self.width, int) and isinstance(self.height, int)
                and self.width > 0 and self.height > 0):
            raise WorkbookError(f"expected positive whole pixel counts, got {self.width} x {self.height}",
                                field="intrinsics")
        if not 0.05 < self.hfov < 3.0:
            raise WorkbookError(f"expected a field of view between 0.05 and 3.0 rad, got {self.hfov}",
                                field="hfov")

    @property
    def fx(self) -> float:
        return (self.width / 2) / np.tan(self.hfov / 2)

    @property
    def fy(self) -> float:
        return self.fx

    # PyBullet's TinyRenderer samples each pixel at its corner rather than its
    # centre (and writes rows bottom-up, then flips them), so the optical
    # axis passes through (W/2, H/2 - 1) in pixel indices, not the image
    # centre ((W-1)/2, (H-1)/2). Measured on a tilted plane: see
    # tests/test_camera.py; with the centre instead, points are off by ~half a
    # pixel (millimetres at table distance).
    @property
    def cx(self) -> float:
        return self.width / 2

    @property
    def cy(self) -> float:
        return self.height / 2 - 1

    @property
    def vfov(self) -> float:
        return 2 * np.arctan((self.height / 2) / self.fy)

    @property
    def K(self) -> np.ndarray:
        """(3, 3) camera matrix."""
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])


@dataclass(frozen=True)
class Lighting:
    """The renderer's light: `direction` points from the scene towards the
    light; `colour` RGB in [0, 1]; ambient, diffuse and specular coefficients."""

    direction: tuple = (0.4, 0.3, 1.0)
    colour: tuple = (1.0, 1.0, 1.0)
    ambient: float = 0.55
    diffuse: float = 0.4
    specular: float = 0.05
    shadow: bool = False

    @classmethod
    def random(cls, rng) -> "Lighting":
        """A plausible indoor light: from somewhere above, slightly tinted,
        dimmer or brighter. `rng` is a seed or a numpy Generator."""
        rng = np.random.default_rng(rng)
        azimuth = rng.uniform(0, 2 * np.pi)
        elevation = rng.uniform(0.5, 1.45)
        direction = (np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth),
                     np.sin(elevation))
        colour = tuple(rng.uniform(0.8, 1.0, 3))
        return cls(direction=tuple(direction), colour=colour, ambient=float(rng.uniform(0.35, 0.7)),
                   diffuse=float(rng.uniform(0.25, 0.55)), specular=float(rng.uniform(0.0, 0.15)))


@dataclass(frozen=True)
class NoiseModel:
    """Depth-sensor noise.

    * Gaussian depth noise whose standard deviation grows with distance, as
      for structured-light sensors: sigma(z) = `sigma0` + `sigma2` (z - 0.4)^2
      metres, z in metres;
    * speckle outliers: a fraction `speckle` of the pixels is thrown along its
      ray by `speckle_range` (min, max) metres, towards or away from the
      camera: isolated points in mid-air (a flying pixel keeps its colour);
    * colour noise: Gaussian with `colour_sigma` on each RGB channel in [0, 1].
    """

    sigma0: float = 0.001
    sigma2: float = 0.0019
    speckle: float = 0.01
    speckle_range: tuple = (0.03, 0.3)
    colour_sigma: float = 0.015

    def sigma(self, z):
        return self.sigma0 + self.sigma2 * (np.asarray(z) - 0.4) ** 2


NO_NOISE = NoiseModel(sigma0=0.0, sigma2=0.0, speckle=0.0, colour_sigma=0.0)


@dataclass
class Frame:
    """One camera frame.

    * ``rgb``  (H, W, 3) uint8;
    * ``depth`` (H, W) float32, metres along the optical axis, with noise;
      NaN where the sensor has no return (nothing there, or out of range);
    * ``labels`` (H, W) int32 ground-truth object label per pixel (an index
      into ``names``; -1 furniture or nothing; -2 a speckle outlier);
    * ``intrinsics`` and ``world_from_camera`` (4, 4) pose of the optical frame;
    * ``window``: a frame may be a window of the full image (see
      `Camera.render(window=...)`); (column, row) of its top-left pixel.
    """

    rgb: np.ndarray
    depth: np.ndarray
    labels: np.ndarray
    intrinsics: Intrinsics
    world_from_camera: np.ndarray
    names: list = field(default_factory=list)
    window: tuple = (0, 0)  # (column, row) of this image's top-left pixel in the full image

    @property
    def K(self) -> np.ndarray:
        """(3, 3) camera matrix of this image (shifted if it is a window)."""
        K = self.intrinsics.K.copy()
        K[0, 2] -= self.window[0]
        K[1, 2] -= self.window[1]
        return K


def camera_pose(spec: CameraSpec, robot, base_yaw: float = 0.0) -> np.ndarray:
    """(4, 4) world-from-optical-frame pose of the camera on the torso.

    The torso link sits at `robot.torso_origin` above the base link, moved
    by the torso joint along its axis, which is -z (as in the original PR2
    model); the camera at `spec.mount` from it, pitched down by
    `spec.pitch`. `base_yaw` (rad) turns the whole robot about z.
    """
    c, s = np.cos(base_yaw), np.sin(base_yaw)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    torso = np.array(robot.torso_origin) + [0, 0, robot.base_link_z - robot.torso_lift]
    position = Rz @ (torso + np.array(spec.mount))
    p = spec.pitch
    forward = Rz @ np.array([np.cos(p), 0.0, -np.sin(p)])
    right = Rz @ np.array([0.0, -1.0, 0.0])
    down = np.cross(forward, right)
    return make_transform(np.column_stack([right, down, forward]), position)


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """(4, 4) world-from-optical-frame pose of a camera at `eye` looking at `target`."""
    eye, target, up = (np.asarray(v, dtype=float) for v in (eye, target, up))
    forward = target - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)
    if np.linalg.norm(right) < 1e-9:
        raise WorkbookError("look_at: `up` is parallel to the viewing direction", field="up")
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    return make_transform(np.column_stack([right, down, forward]), eye)


def depth_to_points(depth: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Back-project a depth image through a pinhole camera.

    `depth` (H, W) metres along the optical axis, NaN (or non-positive) where
    there is no return; `K` (3, 3) intrinsics. Returns (N, 3) float64 points
    in the camera optical frame, one per valid pixel, in row-major pixel order.
    """
    depth = np.asarray(depth, dtype=np.float64)
    return _backproject(depth, K, np.flatnonzero(np.isfinite(depth) & (depth > 0)))


def _backproject(depth: np.ndarray, K: np.ndarray, flat: np.ndarray) -> np.ndarray:
    """(N, 3) camera-frame points of the pixels at flat indices `flat`."""
    v, u = np.divmod(flat, depth.shape[1])
    z = depth.reshape(-1)[flat].astype(np.float64)
    return np.column_stack([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[1, 1], z])


_BLAS = []   # threadpoolctl's controller of the loaded BLAS, made on first use (see _one_blas_thread)


def _one_blas_thread():
    """A context in which BLAS runs on one thread. A frame's transform is a
    (N, 3) by (3, 3) product: on a busy machine BLAS's two threads waited
    for each other, 50 to 140 ms a frame instead of 15 to 20 (the same
    bits: each thread computes whole rows, and no sum is split)."""
    if not _BLAS:
        _BLAS.append(ThreadpoolController())
    return _BLAS[0].limit(limits=1, user_api="blas")


def frame_to_cloud(frame: Frame) -> Cloud:
    """The world-frame coloured cloud of a frame: (N, 3) points, colours,
    ground-truth labels and source pixels (see `workbook.geometry.Cloud`)."""
    flat = np.flatnonzero(np.isfinite(frame.depth) & (frame.depth > 0))
    with _one_blas_thread():
        points = apply(frame.world_from_camera, _backproject(frame.depth, frame.K, flat))
    colors = frame.rgb.reshape(-1, 3)[flat] / 255.0
    labels = frame.labels.reshape(-1)[flat]
    v, u = np.divmod(flat, frame.depth.shape[1])
    pixels = (v + frame.window[1]) * frame.intrinsics.width + u + frame.window[0]  # in the full image
    return Cloud(points, colors, labels, pixels, list(frame.names),
                 (frame.intrinsics.height, frame.intrinsics.width),
                 viewpoint=frame.world_from_camera[:3, 3].copy())


def _projection_matrix(intr: Intrinsics, far: float, window=None):
    """OpenGL projection (column-major, 16 floats) of the window (u0, v0, w, h)
    of the image (default: all of it). Its pixels are exactly those of the
    full image there, so a small window renders a crop at a fraction of the cost."""
    u0, v0, w, h = window or (0, 0, intr.width, intr.height)
    n = RENDER_NEAR
    # The frustum at the near plane, with the renderer's pixel-corner convention.
    left, right = n * (u0 - intr.cx) / intr.fx, n * (u0 + w - intr.cx) / intr.fx
    top, bottom = n * (intr.cy + 1 - v0) / intr.fy, n * (intr.cy + 1 - v0 - h) / intr.fy
    P = np.zeros((4, 4))
    P[0, 0] = 2 * n / (right - left)
    P[0, 2] = (right + left) / (right - left)
    P[1, 1] = 2 * n / (top - bottom)
    P[1, 2] = (top + bottom) / (top - bottom)
    P[2, 2] = -(far + n) / (far - n)
    P[2, 3] = -2 * far * n / (far - n)
    P[3, 2] = -1.0
    return P.T.reshape(-1).tolist()


def _view_matrix(world_from_camera: np.ndarray):
    eye = world_from_camera[:3, 3]
    forward = world_from_camera[:3, 2]
    up = -world_from_camera[:3, 1]
    return pb.computeViewMatrix(eye.tolist(), (eye + forward).tolist(), up.tolist())


@dataclass
class Camera:
    """A camera in a PyBullet client. `near`/`far` (metres) bound the depth kept."""

    client: int
    world_from_camera: np.ndarray
    intrinsics: Intrinsics = Intrinsics()
    near: float = 0.5
    far: float = 4.5
    label_lookup: np.ndarray | None = None
    names: list = field(default_factory=list)

    @classmethod
    def from_scene(cls, scene, *, base_yaw: float = 0.0, torso: float | None = None,
                   intrinsics: Intrinsics | None = None, pose: np.ndarray | None = None) -> "Camera":
        """The torso camera of `scene` with the base turned by `base_yaw` (rad)
        and the torso joint at `torso` (m; default the world's), or a camera
        at `pose`, a (4, 4) world-from-camera."""
        spec = scene.world.camera
        intr = intrinsics or Intrinsics(spec.width, spec.height, spec.hfov)
        mount = scene.world.robot if torso is None else replace(scene.world.robot, torso_lift=float(torso))
        T = pose if pose is not None else camera_pose(spec, mount, base_yaw)
        return cls(scene.client, T, intr, spec.near, spec.far, scene.label_lookup(), list(scene.labels))

    def with_intrinsics(self, **kwargs) -> "Camera":
        return replace(self, intrinsics=replace(self.intrinsics, **kwargs))

    def window_around(self, points, margin: float = 1.0, min_size: int = 32) -> tuple:
        """(u0, v0, w, h): the image window that holds the projection of the
        (N, 3) world `points`, grown by `margin` times its size on every side,
        at least `min_size` pixels wide and high, clipped to the image."""
        T = np.linalg.inv(self.world_from_camera)
        p = apply(T, np.asarray(points, dtype=float))
        p = p[p[:, 2] > RENDER_NEAR]
        intr = self.intrinsics
        if len(p) == 0:
            return (0, 0, intr.width, intr.height)
        u = intr.fx * p[:, 0] / p[:, 2] + intr.cx
        v = intr.fy * p[:, 1] / p[:, 2] + intr.cy
        du = max((u.max() - u.min()) * margin, (min_size - (u.max() - u.min())) / 2, 0)
        dv = max((v.max() - v.min()) * margin, (min_size - (v.max() - v.min())) / 2, 0)
        u0 = int(np.clip(np.floor(u.min() - du), 0, intr.width - 1))
        v0 = int(np.clip(np.floor(v.min() - dv), 0, intr.height - 1))
        u1 = int(np.clip(np.ceil(u.max() + du), u0 + 1, intr.width))
        v1 = int(np.clip(np.ceil(v.max() + dv), v0 + 1, intr.height))
        return (u0, v0, u1 - u0, v1 - v0)

    def render(self, lighting: Lighting | None = None, noise: NoiseModel | None = None,
               seed: int | None = 0, window: tuple | None = None) -> Frame:
        """Render one frame: colour, metric depth with noise, labels.

        `noise=NO_NOISE` gives the clean depth; `seed` fixes the noise (the
        same seed gives the same frame). `window` (u0, v0, w, h) renders only
        that part of the image: the same pixels, much faster.
        """
        lighting = lighting or Lighting()
        noise = noise or NoiseModel()
        intr = self.intrinsics
        u0, v0, W, H = window or (0, 0, intr.width, intr.height)
        if not (0 <= u0 and 0 <= v0 and W >= 1 and H >= 1 and u0 + W <= intr.width and v0 + H <= intr.height):
            raise WorkbookError(f"the window {window} is not inside the {intr.width}x{intr.height} image",
                                field="window")
        far_plane = self.far + 1.0
        _, _, rgba, zbuf, seg = pb.getCameraImage(
            W, H, _view_matrix(self.world_from_camera), _projection_matrix(intr, far_plane, window),
            lightDirection=list(lighting.direction), lightColor=list(lighting.colour),
            lightAmbientCoeff=lighting.ambient, lightDiffuseCoeff=lighting.diffuse,
            lightSpecularCoeff=lighting.specular, shadow=int(lighting.shadow),
            renderer=pb.ER_TINY_RENDERER, physicsClientId=self.client)
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(H, W, 4)[:, :, :3]
        zbuf = np.asarray(zbuf, dtype=np.float64).reshape(H, W)
        seg = np.asarray(seg, dtype=np.int64).reshape(H, W)
        depth = far_plane * RENDER_NEAR / (far_plane - (far_plane - RENDER_NEAR) * zbuf)
        depth[seg < 0] = np.nan  # nothing there: no return
        if self.label_lookup is not None:
            labels = self.label_lookup[np.clip(seg + 1, 0, len(self.label_lookup) - 1)]
        else:
            labels = np.full((H, W), BACKGROUND, np.int32)
        rgb, depth, labels = _add_noise_in_place(rgb, depth, labels, noise, np.random.default_rng(seed))
        depth[(depth < self.near) | (depth > self.far)] = np.nan
        return Frame(rgb, depth.astype(np.float32), labels.astype(np.int32, copy=False), intr,
                     self.world_from_camera.copy(), list(self.names), (u0, v0))


def add_noise(rgb, depth, labels, noise: NoiseModel, rng):
    """Apply `noise` to a clean frame (see NoiseModel); returns new arrays.
    Speckle pixels get label NOISE."""
    return _add_noise_in_place(rgb, depth.copy(), labels.copy(), noise, rng)


def _add_noise_in_place(rgb, depth, labels, noise: NoiseModel, rng):
    """add_noise on `depth` and `labels` themselves (the caller's fresh
    arrays): the same draws in the same order, so the same bits, with fewer
    temporary images."""
    valid = np.isfinite(depth)
    z = depth[valid]
    depth[valid] = z + rng.normal(0.0, 1.0, z.shape) * noise.sigma(z)
    if noise.colour_sigma > 0:
        # noise + rgb / 255 is the same sum as rgb / 255 + noise (IEEE addition commutes)
        rgbf = rng.normal(0.0, noise.colour_sigma, rgb.shape)
        rgbf += rgb / 255.0
    else:
        rgbf = rgb / 255.0
    if noise.speckle > 0:
        idx = np.flatnonzero(valid)
        picked = idx[rng.random(idx.size) < noise.speckle]
        lo, hi = noise.speckle_range
        jump = rng.uniform(lo, hi, picked.size) * rng.choice([-1.0, 1.0], picked.size)
        flat_depth = depth.reshape(-1)
        flat_depth[picked] = np.maximum(flat_depth[picked] + jump, 0.01)
        labels.reshape(-1)[picked] = NOISE
    np.clip(rgbf, 0, 1, out=rgbf)
    rgbf *= 255
    return np.rint(rgbf, out=rgbf).astype(np.uint8), depth, labels
