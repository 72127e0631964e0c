"""Matplotlib pictures for thesis Appendix A (Figs. A.1b, A.3, A.4), all headless-safe.

Taught in ``book/A1_texture_classification.ipynb``.

Import as ``from adherent_lite.texture import plots`` (matplotlib is loaded only here).

>>> import matplotlib
>>> matplotlib.use("Agg")
>>> import matplotlib.pyplot as plt
>>> from adherent_lite import texture
>>> fig, ax = plt.subplots()
>>> plot_palm_image(ax, np.zeros((9, 11), np.uint8)) is ax
True
"""

from __future__ import annotations

import numpy as np

from adherent_lite.texture.dataset import CLASSES, ContactDataset
from adherent_lite.texture.layout import PalmLayout, check_layout, check_images
from adherent_lite.texture.train import Metrics, TrainingHistory


_EDGES = {  # neighbour offset -> (x offsets, y offsets) of the shared pixel edge
    (-1, 0): ((-0.5, 0.5), (-0.5, -0.5)),
    (1, 0): ((-0.5, 0.5), (0.5, 0.5)),
    (0, -1): ((-0.5, -0.5), (-0.5, 0.5)),
    (0, 1): ((0.5, 0.5), (-0.5, 0.5)),
}


def _skin_outline(ax, mask: np.ndarray, color: str = "red") -> None:
    """Draw the border between skin pixels and padding (the red outline of Fig. A.3)."""
    h, w = mask.shape
    for i, j in zip(*np.nonzero(mask)):
        for (di, dj), (xs, ys) in _EDGES.items():
            ii, jj = i + di, j + dj
            if not (0 <= ii < h and 0 <= jj < w) or not mask[ii, jj]:
                ax.plot([j + xs[0], j + xs[1]], [i + ys[0], i + ys[1]], color=color, lw=1.5)


def plot_palm_image(ax, image, layout: PalmLayout | None = None, title: str | None = None, outline: bool = True):
    """One palm frame as a 9×11 grayscale image (white = high pressure, padding black), Fig. A.3."""
    layout = check_layout(layout)
    image = check_images(np.asarray(image)[None], "image", layout)[0]
    ax.imshow(image, cmap="gray", vmin=0, vmax=255, interpolation="nearest")
    if outline:
        _skin_outline(ax, layout.mask)
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=9)
    return ax


def plot_palm_layout(ax_mm, ax_img, layout: PalmLayout | None = None):
    """Taxel centres on the palm in mm with their channel (Fig. A.1b) and their pixels in the image."""
    layout = check_layout(layout)
    x, y = layout.positions_mm.T
    ax_mm.scatter(x, y, s=260, c="tab:red", alpha=0.35)
    for k, (xi, yi) in enumerate(zip(x, y)):
        ax_mm.text(xi, yi, str(layout.channels[k]), ha="center", va="center", fontsize=6)
    ax_mm.set_aspect("equal")
    ax_mm.set_xlabel("x [mm]")
    ax_mm.set_ylabel("y [mm]")
    ax_mm.set_title(f"{layout.hand} palm: taxel centres (channel)", fontsize=9)
    ax_img.imshow(layout.mask, cmap="gray", vmin=0, vmax=1.6, interpolation="nearest")
    for k, (r, c) in enumerate(layout.pixels):
        ax_img.text(c, r, str(layout.channels[k]), ha="center", va="center", fontsize=6)
    _skin_outline(ax_img, layout.mask)
    ax_img.set_title("9×11 image: pixel of each channel", fontsize=9)
    ax_img.set_xticks(range(11))
    ax_img.set_yticks(range(9))


def plot_training_curves(axes, history: TrainingHistory, reference_accuracy: float | None = None):
    """Loss and accuracy per epoch, training vs held-out contacts (two axes)."""
    if not isinstance(history, TrainingHistory):
        raise TypeError(f"history must be a TrainingHistory; got {type(history).__name__}")
    ax_loss, ax_acc = axes
    ep = np.arange(1, history.epochs + 1)
    ax_loss.plot(ep, history.train_loss, label="training (running, dropout on)")
    ax_acc.plot(ep, history.train_accuracy, label="training (running, dropout on)")
    if history.val_loss:
        ax_loss.plot(ep, history.val_loss, label="held-out contacts")
        ax_acc.plot(ep, history.val_accuracy, label="held-out contacts")
    if reference_accuracy is not None:
        ax_acc.axhline(reference_accuracy, color="k", ls="--", lw=1, label=f"thesis test accuracy ({reference_accuracy:.0%}, real data)")
    ax_loss.set_ylabel("binary cross-entropy")
    ax_acc.set_ylabel("frame accuracy")
    for ax in axes:
        ax.set_xlabel("epoch")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)


def plot_confusion(ax, metrics: Metrics):
    """The 2×2 confusion matrix with counts and row-normalized rates."""
    if not isinstance(metrics, Metrics):
        raise TypeError(f"metrics must be a Metrics (from evaluate); got {type(metrics).__name__}")
    cm = metrics.confusion
    rates = cm / np.maximum(cm.sum(axis=1, keepdims=True), 1)
    ax.imshow(rates, cmap="Blues", vmin=0, vmax=1)
    for i in range(2):
        for j in range(2):
            ax.text(j, i, f"{cm[i, j]}\n({rates[i, j]:.0%})", ha="center", va="center",
                    color="white" if rates[i, j] > 0.5 else "black")
    ax.set_xticks([0, 1], [f"pred. {c}" for c in CLASSES])
    ax.set_yticks([0, 1], [f"true {c}" for c in CLASSES])


def plot_contact_predictions(fig, data: ContactDataset, metrics: Metrics, ncols: int = 8):
    """Fig. A.4 analogue: per contact, ground truth vs predicted class over time, errors in red."""
    if not isinstance(data, ContactDataset) or not isinstance(metrics, Metrics):
        raise TypeError("plot_contact_predictions needs a ContactDataset and its Metrics")
    if metrics.predictions.shape != data.labels.shape:
        raise ValueError("metrics were not computed on this dataset (different number of frames)")
    n = len(metrics.contacts)
    nrows = int(np.ceil(n / ncols))
    axes = fig.subplots(nrows, ncols, sharey=True, squeeze=False)
    counters = {0: 0, 1: 0}
    for k, ax in enumerate(axes.flat):
        if k >= n:
            ax.axis("off")
            continue
        sel = data.contact_ids == metrics.contacts[k]
        truth, pred = data.labels[sel], metrics.predictions[sel]
        t = np.arange(truth.size)
        ax.step(t, truth, where="mid", color="k", lw=1.5)
        ax.step(t, pred, where="mid", color="tab:blue", lw=1)
        ax.fill_between(t, truth, pred, step="mid", color="red", alpha=0.6)
        counters[int(truth[0])] += 1
        name = f"{'PR'[int(truth[0])]}{counters[int(truth[0])]}"
        ax.set_title(f"{name}: {metrics.contact_accuracy[k]:.0%}", fontsize=7)
        ax.set_xticks([])
        ax.set_yticks([0, 1], ["P", "R"], fontsize=6)
        ax.set_ylim(-0.15, 1.15)
    return axes
