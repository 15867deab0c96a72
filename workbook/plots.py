"""matplotlib figures, so that a notebook cell reads `plot_frame(frame)`."""
from __future__ import annotations

import numpy as np


def _plt():
    # matplotlib picks a non-interactive backend by itself when there is no display.
    import matplotlib.pyplot as plt
    return plt


def plot_frame(frame, axes=None, depth_max: float | None = 2.0):
    """The colour image, the depth image (metres; colours saturate at
    `depth_max`) and the ground-truth labels, with the objects' names."""
    plt = _plt()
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
    plt = _plt()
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
    plt = _plt()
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
    from .cloud import Cloud
    from .viewer import cluster_colour
    plt = _plt()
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
    plt = _plt()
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
    from .yamlio import atomic_write
    return atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, bbox_inches="tight", format="png"))


def plot_images(images, titles=None, ncols=None, size=4.0):
    """Several images side by side (e.g. one scene under different lights)."""
    plt = _plt()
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
    plt = _plt()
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
    plt = _plt()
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
    plt = _plt()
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


def plot_histograms(features, names, config, title=None):
    """One row per object: its colour histograms (three channels) and its
    normal histograms (x, y, z), from (K, D) `features` (one row per object,
    e.g. a mean over its views), as `workbook.features` lays them out."""
    plt = _plt()
    features = np.asarray(features)
    cb, nb = config.colour_bins, config.normal_bins
    channel_names = ("hue", "saturation", "value") if config.colour_space == "hsv" else ("red", "green", "blue")
    fig, axes = plt.subplots(len(names), 2, figsize=(12, 1.3 * len(names) + 0.8), squeeze=False, sharex="col")
    for i, name in enumerate(names):
        colour = features[i, :3 * cb].reshape(3, cb)
        normal = features[i, 3 * cb:3 * cb + 3 * nb].reshape(3, nb)
        for k in range(3):
            axes[i, 0].bar(np.arange(cb) + k * (cb + 2), colour[k], width=1.0, color=f"C{k}",
                           label=channel_names[k] if i == 0 else None)
            axes[i, 1].bar(np.arange(nb) + k * (nb + 1), normal[k], width=1.0, color=f"C{k + 3}",
                           label="n" + "xyz"[k] if i == 0 else None)
        axes[i, 0].set_ylabel(name, rotation=0, ha="right", va="center")
        for ax in axes[i]:
            ax.set_yticks([])
    axes[0, 0].set_title(f"colour ({config.colour_space.upper()}, {cb} bins per channel)")
    axes[0, 1].set_title(f"surface normals ({nb} bins per component, -1 to 1)")
    axes[0, 0].legend(ncol=3, fontsize=7, loc="upper right")
    axes[0, 1].legend(ncol=3, fontsize=7, loc="upper right")
    for ax in axes[-1]:
        ax.set_xticks([])
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_grid(table, ax=None):
    """CV accuracy against C for each kernel, from `classifier.study(...)['table']`."""
    plt = _plt()
    if ax is None:
        _, ax = plt.subplots(figsize=(6.5, 4))
    for kernel in dict.fromkeys(r["kernel"] for r in table):
        rows = sorted((r for r in table if r["kernel"] == kernel), key=lambda r: r["C"])
        C = [r["C"] for r in rows]
        mean = np.array([r["mean"] for r in rows])
        std = np.array([r["std"] for r in rows])
        ax.errorbar(C, mean, yerr=std, marker="o", capsize=3, label=kernel)
    ax.set_xscale("log")
    ax.set_xlabel("C")
    ax.set_ylabel("cross-validated accuracy")
    ax.grid(alpha=0.3)
    ax.legend()
    return ax.figure


def plot_confusion(matrix, names, normalised: bool = False, ax=None, title=None):
    """A confusion matrix (rows: true object, columns: predicted)."""
    from sklearn.metrics import ConfusionMatrixDisplay
    plt = _plt()
    if ax is None:
        _, ax = plt.subplots(figsize=(6.5, 5.5))
    display = ConfusionMatrixDisplay(np.asarray(matrix), display_labels=names)
    display.plot(ax=ax, cmap="Blues", colorbar=False, values_format=".2f" if normalised else "d",
                 xticks_rotation=45)
    ax.set_title(title or ("normalised confusion matrix" if normalised else "confusion matrix"))
    ax.figure.tight_layout()
    return ax.figure


def plot_visibility(records, rows, ax=None):
    """Each object's visible fraction, correct (green) or not (red), and the
    accuracy per visibility bin (`clutter.accuracy_by_visibility`)."""
    plt = _plt()
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 3.8))
    rng = np.random.default_rng(0)
    visible = np.array([r["visible"] for r in records])
    correct = np.array([r["correct"] for r in records])
    jitter = rng.uniform(-0.03, 0.03, len(records))
    ax.scatter(visible[correct], 1.08 + jitter[correct], s=8, c="tab:green", label="labelled correctly")
    ax.scatter(visible[~correct], -0.08 + jitter[~correct], s=12, c="tab:red", label="wrong or missed")
    for r in rows:
        if r.get("summary") or r["accuracy"] is None:
            continue
        ax.plot([r["from"], r["to"]], [r["accuracy"]] * 2, c="k", lw=2)
        ax.text((r["from"] + r["to"]) / 2, r["accuracy"] - 0.07, f"{r['accuracy']:.0%} of {r['objects']}",
                ha="center", fontsize=8)
    ax.set_xlabel("visible fraction of the object")
    ax.set_ylabel("accuracy in the bin")
    ax.set_xlim(0, 1.02)
    ax.set_ylim(-0.2, 1.2)
    ax.legend(loc="center left", fontsize=8)
    ax.grid(alpha=0.3)
    return ax.figure


def plot_failure(frame, pixels, title, features=None, reference=None, config=None, names=None):
    """A failure, side by side: the part of the colour image around `pixels`
    (flat indices into the full image), and, given `features` (D,) and the
    mean `reference` (2, D) of the true and the predicted class, their colour
    and normal histograms."""
    plt = _plt()
    H, W = frame.intrinsics.height, frame.intrinsics.width
    v, u = np.divmod(np.asarray(pixels), W)
    pad = 12
    v0, v1 = max(v.min() - pad, 0), min(v.max() + pad, H)
    u0, u1 = max(u.min() - pad, 0), min(u.max() + pad, W)
    crop = frame.rgb[v0 - frame.window[1]:v1 - frame.window[1], u0 - frame.window[0]:u1 - frame.window[0]]
    panels = 1 if features is None else 3
    fig, axes = plt.subplots(1, panels, figsize=(4 + 4.5 * (panels - 1), 3.2), squeeze=False)
    axes[0, 0].imshow(crop)
    axes[0, 0].set_title(title, fontsize=9)
    axes[0, 0].axis("off")
    if features is not None:
        cb, nb = config.colour_bins, config.normal_bins
        for ax, part, label in ((axes[0, 1], slice(0, 3 * cb), "colour histograms"),
                                (axes[0, 2], slice(3 * cb, 3 * cb + 3 * nb), "normal histograms")):
            ax.step(np.arange(part.stop - part.start), features[part], where="mid", label="this cluster", c="k")
            for row, name, c in zip(reference, names, ("tab:green", "tab:red")):
                ax.step(np.arange(part.stop - part.start), row[part], where="mid", label=f"mean {name}", c=c, alpha=0.7)
            ax.set_title(label, fontsize=9)
            ax.set_yticks([])
            ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def plot_ik_errors(runs: dict, position_tol: float | None = None, angle_tol: float | None = None, axes=None):
    """How an IK iteration closes in on its target: `runs` maps a label to
    (position errors (K,) metres, angle errors (K,) radians), one value per
    iteration. Drawn in millimetres and degrees on log axes, with the
    tolerances (metres, radians) as dashed lines."""
    plt = _plt()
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


def plot_novelty(names, distance, threshold: float, confidence=None, known=None, axes=None):
    """The unknown-object test, one horizontal bar per cluster: its
    `distance` (K,) to the nearest reference view of the class it was given,
    against the `threshold` (a dashed line; farther is "unknown"), and, given
    `confidence` (K,), its softmax confidence beside it. `known` (K,) bool
    colours the bars: True for objects in the catalogue (blue), False for
    the others (orange). `names` (K,) labels the bars."""
    plt = _plt()
    names = [str(n) for n in names]
    distance = np.asarray(distance, dtype=float)
    panels = 1 if confidence is None else 2
    if axes is None:
        fig, axes = plt.subplots(1, panels, figsize=(5.5 * panels, 0.35 * len(names) + 1.6), squeeze=False,
                                 sharey=True)
        axes = axes[0]
    else:
        axes = np.atleast_1d(axes)
        fig = axes[0].figure
    known = np.ones(len(names), bool) if known is None else np.asarray(known, bool)
    colours = np.where(known, "tab:blue", "tab:orange")
    y = np.arange(len(names))
    values = [distance] if confidence is None else [np.asarray(confidence, dtype=float), distance]
    titles = ["distance to the nearest reference view"] if confidence is None else \
        ["softmax confidence of the SVM's label", "distance to the nearest reference view"]
    for ax, v, title in zip(axes, values, titles):
        ax.barh(y, v, color=colours)
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3, axis="x")
    axes[0].set_yticks(y, names)
    axes[0].invert_yaxis()
    axes[-1].axvline(threshold, ls="--", c="k", lw=1)
    axes[-1].text(threshold, len(names) - 0.4, f" threshold {threshold:.2f}", va="top", fontsize=8)
    axes[-1].set_xlabel("L1 distance between colour histograms (0 to 6)")
    if confidence is not None:
        axes[0].set_xlim(0, 1)
        axes[0].set_xlabel("confidence")
    from matplotlib.patches import Patch
    axes[0].legend(handles=[Patch(color="tab:blue", label="in the catalogue"),
                            Patch(color="tab:orange", label="not in the catalogue")], fontsize=8, loc="lower right")
    fig.tight_layout()
    return fig


def plot_normal_histograms(histograms: dict, value_range=(-1.0, 1.0), ncols: int = 2, axes=None):
    """Normal histograms side by side, one panel per entry of `histograms`
    (title -> (3 * bins,) the x, y and z components' histograms, as
    `features.normal_histogram` makes them), each component a step line over
    the component's value."""
    plt = _plt()
    n = len(histograms)
    ncols = min(ncols, n)
    nrows = int(np.ceil(n / ncols))
    if axes is None:
        fig, axes = plt.subplots(nrows, ncols, figsize=(4.8 * ncols, 2.8 * nrows), squeeze=False,
                                 sharex=True, sharey=True)
    else:
        axes = np.atleast_2d(axes)
        fig = axes.flat[0].figure
    low, high = value_range
    for ax, (title, h) in zip(axes.flat, histograms.items()):
        h = np.asarray(h, dtype=float).reshape(3, -1)
        bins = h.shape[1]
        centres = low + (np.arange(bins) + 0.5) * (high - low) / bins
        for k in range(3):
            ax.step(centres, h[k], where="mid", color=f"C{k + 3}", label="n" + "xyz"[k])
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    for ax in axes[-1]:
        ax.set_xlabel("component of the unit normal")
    for ax in axes[:, 0]:
        ax.set_ylabel("fraction of points")
    fig.tight_layout()
    return fig


def figure_png(fig, dpi: int = 90) -> bytes:
    """A figure as PNG bytes (for an ipywidgets.Image), and the figure
    closed, so that the inline backend does not show it a second time."""
    import io
    plt = _plt()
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
    import ipywidgets as widgets

    def update(_change=None):
        function(**{name: control.value for name, control in controls.items()})

    for control in controls.values():
        control.observe(update, names="value")
    update()
    return widgets.VBox([*controls.values(), *shown])


def plot_scores(scores: dict, ax=None, title=None, xlabel="cross-validated accuracy"):
    """A horizontal bar per choice, {name: accuracy (a fraction)}, with its
    value written beside it, in the order given."""
    plt = _plt()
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
