"""Matplotlib pictures of human motions (headless): stick figures with the WBGR frames numbered.

Taught in ``book/07_mocap_and_retargeting.ipynb``.
"""

from __future__ import annotations

import numpy as np

from adherent_lite.mocap.segments import WBGR_SEGMENTS


def draw_triad(ax, position, R, length: float = 0.08, label: str | None = None) -> None:
    """Draw a frame's x (red), y (green), z (blue) axes at ``position`` on a 3D axis, with a label."""
    for k, color in enumerate(("r", "g", "b")):
        end = position + length * R[:, k]
        ax.plot(*np.stack([position, end]).T, color=color, lw=1.5)
    if label is not None:
        ax.text(*(position + 0.03), label, fontsize=8, weight="bold")


def plot_human(ax, motion, frame: int = 0, color="0.3", numbered: bool = True, offset=(0.0, 0.0, 0.0)):
    """Stick figure of ``motion`` at ``frame``; with ``numbered``, triads 1..13 at the WBGR segments
    (thesis Fig. 5.1 numbering, in ``WBGR_SEGMENTS`` order). Returns ``ax``.

    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import matplotlib.pyplot as plt
    >>> from adherent_lite.mocap.synth import generate_clip
    >>> ax = plt.figure().add_subplot(projection="3d")
    >>> plot_human(ax, generate_clip("forward", 5.0).motion) is ax
    True
    """
    if not 0 <= frame < motion.n_frames:
        raise ValueError(f"frame must be in [0, {motion.n_frames}); got {frame}")
    P = motion.positions[frame] + np.asarray(offset, dtype=float)
    for j, p in enumerate(motion.parents):
        if p >= 0 and np.all(np.isfinite(P[[p, j]])):
            ax.plot(*P[[p, j]].T, color=color, lw=2, marker="o", ms=2)
    if numbered and motion.segment_map is not None:
        for i, seg in enumerate(WBGR_SEGMENTS, start=1):
            j = motion.index(seg)
            if np.all(np.isfinite(P[j])):
                draw_triad(ax, P[j], motion.orientations[frame, j], label=str(i))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    finite = P[np.all(np.isfinite(P), axis=1)]
    centre, radius = 0.5 * (finite.max(0) + finite.min(0)), 0.55 * np.max(finite.max(0) - finite.min(0))
    for axis, c in zip("xyz", centre):
        getattr(ax, f"set_{axis}lim")(c - radius, c + radius)
    return ax
