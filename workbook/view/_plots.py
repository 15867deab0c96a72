"""matplotlib figures, so that a notebook cell reads `plot_frame(frame)`:
frames, clouds and clusters, the pipeline's stages, sweeps and scores, and
the widgets that redraw them (the recognition lessons' figures are in
`workbook.view`)."""
from __future__ import annotations

import io

import ipywidgets as widgets
# matplotlib picks a non-interactive backend by itself when there is no display.
import matplotlib.pyplot as plt
import numpy as np

from ..geometry import Cloud
from ._palette import cluster_colour
from ..base import atomic_write


def plot_frame(frame, axes=None, depth_max: float | None = 2.0):
    """The colour image, the depth image (metres; colours saturate at
    `depth_max`) and the ground-truth labels, with the objects' names."""
    if axes is None:
        fig, axes = plt.subplots(1, 3, figsize=(16, 4))
    else:
        fig = axes[0].figure
    axes[0].imshow(frame.rgb)
    axes[0].set_title("RGB")
    im = axes[1].imshow(frame.depth, cmap="viridis", vmax=depth_max)
    axes[1].set_title(f"depth (m; {depth_max:g} m and beyond share a colour; white = no return)"
                      if depth_max else "depth (m), white = no return", fontsize=9)
    fig.colorbar(im, ax=axes[1], fraction=0.035)
    labels = np.where(frame.labels >= 0, frame.labels, np.nan)
    n = max(len(frame.names), 1)
    lab = axes[2].imshow(labels, cmap=plt.get_cmap("tab10", 10), vmin=-0.5, vmax=9.5, interpolation="nearest")
    axes[2].set_title("ground-truth objects (grading only)")
    bar = fig.colorbar(lab, ax=axes[2], fraction=0.035, ticks=range(min(n, 10)))
    bar.ax.set_yticklabels(frame.names[:10], fontsize=7)
    for ax in axes:
        ax.set_xticks([])
        ax.set_yticks([])
    fig.tight_layout()
    return fig


def plot_cloud(cloud, ax=None, max_points: int = 30_000, seed: int = 0, box=None, elev=30, azim=195,
               title="point cloud (world frame)"):
    """A 3D scatter of a Cloud in its own colours, subsampled (seeded).
    `box` ((xmin, xmax), (ymin, ymax), (zmin, zmax)) crops the view."""
    points, colors = cloud.points, cloud.colors
    if box is not None:
        (x0, x1), (y0, y1), (z0, z1) = box
        keep = ((points[:, 0] > x0) & (points[:, 0] < x1) & (points[:, 1] > y0) & (points[:, 1] < y1)
                & (points[:, 2] > z0) & (points[:, 2] < z1))
        points, colors = points[keep], colors[keep]
    if len(points) > max_points:
        idx = np.random.default_rng(seed).choice(len(points), max_points, replace=False)
        points, colors = points[idx], colors[idx]
    if ax is None:
        fig = plt.figure(figsize=(7, 6))
        ax = fig.add_subplot(projection="3d")
    ax.scatter(points[:, 0], points[:, 1], points[:, 2], c=colors, s=0.5, depthshade=False)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.view_init(elev=elev, azim=azim)
    if len(points):
        lo, hi = points.min(0), points.max(0)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(np.maximum(hi - lo, 1e-3), zoom=1.1)  # metres the same length on every axis
    ax.set_title(title)
    return ax.figure


TABLE_BOX = ((0.3, 0.9), (-0.55, 0.55), (0.55, 1.0))


def plot_frame_and_cloud(frame, cloud, box=TABLE_BOX, clusters=None):
    """The rendered colour frame beside its point cloud (cropped to the
    table), and, given a list of cluster Clouds, the clusters each in its own
    colour (the cluster mask)."""
    panels = 3 if clusters is not None else 2
    fig = plt.figure(figsize=(6.5 * panels, 5))
    ax0 = fig.add_subplot(1, panels, 1)
    ax0.imshow(frame.rgb)
    ax0.set_title(f"rendered RGB frame, {frame.intrinsics.width}x{frame.intrinsics.height}")
    ax0.axis("off")
    ax1 = fig.add_subplot(1, panels, 2, projection="3d")
    plot_cloud(cloud, ax=ax1, box=box, title="its point cloud above the table, world frame")
    if clusters is not None:
        ax2 = fig.add_subplot(1, panels, 3, projection="3d")
        plot_clusters(clusters, ax=ax2)
    fig.tight_layout()
    return fig


def plot_clusters(clusters, ax=None, labels=None, title=None):
    """Each cluster (a Cloud or (N, 3) array) in its own colour, with an
    optional text label at its centroid."""
    if ax is None:
        fig = plt.figure(figsize=(7, 6))
        ax = fig.add_subplot(projection="3d")
    points = [c.points if isinstance(c, Cloud) else np.asarray(c) for c in clusters]
    if points:
        merged = np.concatenate(points)
        colours = np.concatenate([np.tile(cluster_colour(i), (len(p), 1)) for i, p in enumerate(points)])
        plot_cloud(Cloud(merged, colours), ax=ax, title=title or f"{len(points)} clusters")
        for i, p in enumerate(points):
            if labels is not None and len(p):
                ax.text(*p.mean(axis=0) + [0, 0, 0.06], str(labels[i]), ha="center", fontsize=8)
    else:
        ax.set_title(title or "no clusters")
    return ax.figure


def plot_noise_model(noise, z=None, ax=None, mark: float | None = None):
    """The depth noise's standard deviation against distance; `mark` draws a
    line at one distance (e.g. the table's)."""
    z = np.linspace(0.5, 4.5, 100) if z is None else z
    if ax is None:
        _, ax = plt.subplots(figsize=(5, 3.5))
    ax.plot(z, 1000 * noise.sigma(z))
    if mark is not None:
        ax.axvline(mark, color="grey", ls="--")
        ax.annotate(f"{1000 * noise.sigma(mark):.1f} mm at {mark:.2f} m", (mark, 1000 * noise.sigma(mark)),
                    xytext=(10, 10), textcoords="offset points")
    ax.set_xlabel("distance along the optical axis (m)")
    ax.set_ylabel("depth noise sigma (mm)")
    ax.grid(alpha=0.3)
    return ax.figure


def save_figure(fig, path):
    """Save a figure as PNG atomically."""
    return atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, bbox_inches="tight", format="png"))


def plot_images(images, titles=None, ncols=None, size=4.0):
    """Several images side by side (e.g. one scene under different lights)."""
    n = len(images)
    ncols = ncols or n
    nrows = int(np.ceil(n / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(size * ncols, size * 0.75 * nrows), squeeze=False)
    for i, ax in enumerate(axes.flat):
        ax.axis("off")
        if i < n:
            ax.imshow(images[i])
            if titles:
                ax.set_title(titles[i])
    fig.tight_layout()
    return fig


def plot_stages(results: dict, ax=None):
    """Points left and milliseconds spent after each stage, for several runs
    of the pipeline side by side: `results` maps a name to a PerceptionResult."""
    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(13, 4))
    width = 0.8 / len(results)
    for i, (name, r) in enumerate(results.items()):
        stages = r.stages[1:]
        x = np.arange(len(stages)) + i * width
        ax0.bar(x, [s.points for s in stages], width, label=name)
        ax1.bar(x, [s.ms for s in stages], width, label=f"{name}: {r.total_ms:.0f} ms in all")
        for xi, s in zip(x, stages):
            ax0.text(xi, s.points, s.name, rotation=90, ha="center", va="bottom", fontsize=7)
            ax1.text(xi, s.ms, s.name, rotation=90, ha="center", va="bottom", fontsize=7)
    ax0.set_yscale("log")
    ax0.set_ylabel("points left after the stage")
    ax1.set_ylabel("milliseconds spent in the stage")
    for ax in (ax0, ax1):
        ax.set_xticks([])
        ax.set_xlabel("stages, in the order each pipeline runs them")
        ax.legend()
    fig.tight_layout()
    return fig


def plot_sweep(values, xs, ys, xlabel, ylabel, title="", fmt="{:.0f}", cmap="viridis", good=None, vmax=None):
    """A heat-map of `values` (len(ys), len(xs)) with each cell written in;
    cells equal to `good` get a white frame; colours saturate at `vmax`."""
    values = np.asarray(values, dtype=float)
    fig, ax = plt.subplots(figsize=(1.1 * len(xs) + 2, 0.6 * len(ys) + 1.5))
    im = ax.imshow(values, cmap=cmap, aspect="auto", origin="lower", vmax=vmax)
    ax.set_xticks(range(len(xs)), [str(x) for x in xs])
    ax.set_yticks(range(len(ys)), [str(y) for y in ys])
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    for i in range(len(ys)):
        for j in range(len(xs)):
            ax.text(j, i, fmt.format(values[i, j]), ha="center", va="center", color="w", fontsize=9)
            if good is not None and values[i, j] == good:
                ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, ec="white", lw=2))
    ax.set_title(title)
    fig.colorbar(im, ax=ax, fraction=0.04)
    fig.tight_layout()
    return fig


def plot_ransac_iterations(fractions=(0.3, 0.5, 0.7, 0.9), n=3, max_iterations=200, ax=None):
    """Chance that RANSAC has drawn at least one all-inlier sample of `n`
    points after k iterations, 1 - (1 - w^n)^k, for inlier fractions w."""
    k = np.arange(1, max_iterations + 1)
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 3.5))
    for w in fractions:
        ax.plot(k, 1 - (1 - w ** n) ** k, label=f"{w:.0%} inliers")
    ax.set_xlabel("iterations")
    ax.set_ylabel("P(at least one clean sample)")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend()
    return ax.figure


def plot_ik_errors(runs: dict, position_tol: float | None = None, angle_tol: float | None = None, axes=None):
    """How an IK iteration closes in on its target: `runs` maps a label to
    (position errors (K,) metres, angle errors (K,) radians), one value per
    iteration. Drawn in millimetres and degrees on log axes, with the
    tolerances (metres, radians) as dashed lines."""
    if axes is None:
        fig, axes = plt.subplots(1, 2, figsize=(10, 3.4))
    else:
        fig = axes[0].figure
    for label, (pos, ang) in runs.items():
        axes[0].semilogy(np.arange(len(pos)), 1000 * np.maximum(np.asarray(pos, float), 1e-6), "o-", ms=3, label=label)
        axes[1].semilogy(np.arange(len(ang)), np.degrees(np.maximum(np.asarray(ang, float), 1e-8)), "o-", ms=3,
                         label=label)
    for ax, tol, scale, what in ((axes[0], position_tol, 1000, "position error (mm)"),
                                 (axes[1], angle_tol, np.degrees(1.0), "angle error (degrees)")):
        if tol is not None:
            ax.axhline(tol * scale, ls="--", c="k", lw=1, label="tolerance")
        ax.set_xlabel("iteration")
        ax.set_ylabel(what)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def figure_png(fig, dpi: int = 90) -> bytes:
    """A figure as PNG bytes (for an ipywidgets.Image), and the figure
    closed, so that the inline backend does not show it a second time."""
    buffer = io.BytesIO()
    fig.savefig(buffer, dpi=dpi, bbox_inches="tight", format="png")
    plt.close(fig)
    return buffer.getvalue()


def live(function, *shown, **controls):
    """Sliders without an Output widget: calls `function(**values)` now and
    again whenever one of `controls` (ipywidgets, by keyword argument)
    changes, and returns the controls with the widgets in `shown` below them
    in a VBox, to display. `function` shows what it made by setting those
    widgets itself (an Image's value from `figure_png`, an HTML's value) or
    in the meshcat viewer; what it returns is ignored.

    ipywidgets.interact would put the function's output in an Output widget.
    Tools that run a notebook unattended (nbclient, hence nbconvert and
    papermill) imitate an Output widget by sending its outputs back to the
    kernel on the shell channel, and then can miss the cell's own reply
    there until their per-cell timeout (jupyter/nbclient#312): a large
    figure made a 1 s cell take the whole timeout. Widgets whose value is set
    from the kernel go only from the kernel to the front end."""

    def update(_change=None):
        function(**{name: control.value for name, control in controls.items()})

    for control in controls.values():
        control.observe(update, names="value")
    update()
    return widgets.VBox([*controls.values(), *shown])


def plot_scores(scores: dict, ax=None, title=None, xlabel="cross-validated accuracy"):
    """A horizontal bar per choice, {name: accuracy (a fraction)}, with its
    value written beside it, in the order given."""
    names, values = list(scores), [float(v) for v in scores.values()]
    if ax is None:
        _, ax = plt.subplots(figsize=(6.5, 0.45 * len(names) + 1.0))
    bars = ax.barh(range(len(names)), values, color="tab:blue")
    ax.bar_label(bars, labels=[f"{v:.3f}" for v in values], padding=3)
    ax.set_yticks(range(len(names)), names)
    ax.invert_yaxis()
    ax.set_xlim(0, 1.1)
    ax.set_xlabel(xlabel)
    if title:
        ax.set_title(title)
    ax.figure.tight_layout()
    return ax.figure
