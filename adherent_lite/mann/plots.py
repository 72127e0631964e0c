"""Matplotlib figures of the MANN chapter (thesis Figs. 5.5–5.12 analogues); headless-safe, each
draws on the axes it is given and returns them.

Taught in ``book/08_mann.ipynb``.
"""

from __future__ import annotations

import numpy as np

from adherent_lite.mann import joystick


def plot_joystick(ax, motion_direction, facing_direction, predicted=None, axes=joystick.AXES):
    """Fig. 5.5 analogue: the semi-ellipses, u = {P*, D*} for a joystick reading and, with
    ``predicted`` ((r, 2) positions, (r, 2) directions in the local frame), the blended trajectory."""
    a = np.linspace(0, np.pi, 100)
    forward, backward, side = joystick.check_axes(axes)
    ax.plot(forward * np.sin(a), side * np.cos(a), "k", lw=1)
    ax.plot(-backward * np.sin(a), side * np.cos(a), "k", lw=1)
    u = joystick.desired_trajectory(motion_direction, facing_direction, axes=axes)
    ax.plot(*u.positions.T, "o", color="tab:gray", label="user u: P*")
    ax.quiver(*u.positions.T, *u.directions.T, color="tab:gray", scale=12, width=0.004)
    if predicted is not None:
        P, D = predicted
        ax.plot(*np.asarray(P).T, "o", color="tab:pink", label="network prediction")
        bp = joystick.blend(P, u.positions, joystick.TAU_P)
        bd = joystick.blend(D, u.directions, joystick.TAU_D)
        ax.plot(*bp.T, "o", color="tab:green", label="blended (next input)")
        ax.quiver(*bp.T, *bd.T, color="tab:green", scale=12, width=0.004)
    ax.plot(0, 0, "r^")
    ax.set_aspect("equal")
    ax.set_xlabel("local x (forward) [m]")
    ax.set_ylabel("local y (left) [m]")
    ax.legend(fontsize=7, loc="lower left")
    return ax


def plot_footsteps(ax, trajectory, steps, title: str = ""):
    """Top view (Figs. 5.6–5.9 analogue): base path and footsteps (left blue, right red)."""
    ax.plot(*trajectory.base_positions[:, :2].T, "k-", lw=1, label="base")
    for foot, color in (("left", "tab:blue"), ("right", "tab:red")):
        sel = steps.feet == foot
        ax.plot(*steps.positions[sel].T, "s", color=color, ms=5, label=f"{foot} footsteps")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    return ax


def plot_blending(ax, t, blending, phases=()):
    """Fig. 5.11 analogue: θ_k(t), with ``phases`` = [(start, end, label), ...] shaded alternately."""
    for i, (a, b, label) in enumerate(phases):
        ax.axvspan(a, b, color="0.92" if i % 2 else "0.85", lw=0)
        ax.text(0.5 * (a + b), 1.02, label, ha="center", va="bottom", fontsize=7)
    for k in range(blending.shape[1]):
        ax.plot(t, blending[:, k], label=f"θ{k + 1}")
    ax.set_ylim(0, 1.1)
    ax.set_xlabel("t [s]")
    ax.legend(fontsize=7, ncol=blending.shape[1], loc="upper right")
    return ax
