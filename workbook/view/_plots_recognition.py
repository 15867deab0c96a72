"""matplotlib figures of the recognition lessons (notebooks 05-07 and 09):
feature histograms, the SVM's grid and confusion matrix, recognition
failures, accuracy against visibility, and the unknown-object test."""
from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Patch
from sklearn.metrics import ConfusionMatrixDisplay


# Colour channels drawn in colours that say which channel they are: RGB's in their
# own colours; HSV's in three that none of them could be taken for.
CHANNEL_COLOURS = {"rgb": ("tab:red", "tab:green", "tab:blue"), "hsv": ("tab:purple", "tab:olive", "dimgray")}
NORMAL_COLOURS = ("tab:cyan", "tab:pink", "tab:brown")


def plot_histograms(features, names, config, title=None, parts=("colour", "normals")):
    """One row per object: its colour histograms (three channels) and its
    normal histograms (x, y, z), from (K, D) `features` (one row per object,
    e.g. a mean over its views), as `workbook.perception` lays them out.
    `parts` chooses the columns drawn: ("colour",), ("normals",) or both."""
    features = np.asarray(features)
    cb, nb = config.colour_bins, config.normal_bins
    channel_names = ("hue", "saturation", "value") if config.colour_space == "hsv" else ("red", "green", "blue")
    channel_colours = CHANNEL_COLOURS[config.colour_space]
    fig, axes = plt.subplots(len(names), len(parts), figsize=(6 * len(parts), 1.3 * len(names) + 0.8),
                             squeeze=False, sharex="col")
    column = {part: axes[:, k] for k, part in enumerate(parts)}
    for i, name in enumerate(names):
        colour = features[i, :3 * cb].reshape(3, cb) if "colour" in column else None
        normal = features[i, 3 * cb:3 * cb + 3 * nb].reshape(3, nb) if "normals" in column else None
        for k in range(3):
            if "colour" in column:
                column["colour"][i].bar(np.arange(cb) + k * (cb + 2), colour[k], width=1.0, color=channel_colours[k],
                                        label=channel_names[k] if i == 0 else None)
            if "normals" in column:
                column["normals"][i].bar(np.arange(nb) + k * (nb + 1), normal[k], width=1.0, color=NORMAL_COLOURS[k],
                                         label="n" + "xyz"[k] if i == 0 else None)
        axes[i, 0].set_ylabel(name, rotation=0, ha="right", va="center")
        for ax in axes[i]:
            ax.set_yticks([])
    titles = {"colour": f"colour ({config.colour_space.upper()}, {cb} bins per channel)",
              "normals": f"surface normals ({nb} bins per component, -1 to 1)"}
    for part, col in column.items():
        col[0].set_title(titles[part])
        col[0].legend(ncol=3, fontsize=7, loc="upper right")
    for ax in axes[-1]:
        ax.set_xticks([])
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_grid(table, ax=None):
    """CV accuracy against C for each kernel, from `classifier.study(...)['table']`."""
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


def plot_novelty(names, distance, threshold: float, confidence=None, known=None, axes=None):
    """The unknown-object test, one horizontal bar per cluster: its
    `distance` (K,) to the nearest reference view of the class it was given,
    against the `threshold` (a dashed line; farther is "unknown"), and, given
    `confidence` (K,), the SVM's margin for its label beside it (see
    learning.svm_margins; dotted lines at 0, a boundary, and 1, the margin's edge). `known` (K,) bool
    colours the bars: True for objects in the catalogue (blue), False for
    the others (orange). `names` (K,) labels the bars."""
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
        ["the SVM's margin for its label", "distance to the nearest reference view"]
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
        for edge in (0.0, 1.0):
            axes[0].axvline(edge, ls=":", c="grey", lw=1)
        margins = np.r_[0.0, 1.5, values[0]]
        axes[0].set_xlim(margins.min() - 0.05, margins.max() + 0.05)
        axes[0].set_xlabel("margin (0: on a boundary, 1: on the margin's edge)")
    axes[0].legend(handles=[Patch(color="tab:blue", label="in the catalogue"),
                            Patch(color="tab:orange", label="not in the catalogue")], fontsize=8, loc="lower right")
    fig.tight_layout()
    return fig


def plot_normal_histograms(histograms: dict, value_range=(-1.0, 1.0), ncols: int = 2, axes=None):
    """Normal histograms side by side, one panel per entry of `histograms`
    (title -> (3 * bins,) the x, y and z components' histograms, as
    `features.normal_histogram` makes them), each component a step line over
    the component's value."""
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
            ax.step(centres, h[k], where="mid", color=NORMAL_COLOURS[k], label="n" + "xyz"[k])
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
