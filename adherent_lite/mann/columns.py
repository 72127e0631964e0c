"""Feature columns the training options of :mod:`adherent_lite.mann.train` act on, for the inputs of
Eq. (5.4.1) (137) and Eq. (6.3.1) (161) and the outputs of Eqs. (5.4.2)/(6.3.2): the joint blocks
that share a z-score scale (``--shared-joint-std``), the residual joint outputs
(``--residual-joints``) and the inputs the training noise perturbs (``--noise-on``).

Taught in ``book/08_mann.ipynb``.
"""

from __future__ import annotations

import numpy as np


def joint_std_groups(input_size: int) -> dict:
    """``x_std_groups`` and ``y_std_groups`` of :func:`~adherent_lite.mann.train.train_mann` for Eq. (5.4.1)/(5.4.2) features
    (137 → 101) or the crouching ones (161 → 113): s_{i−1}, ṡ_{i−1} of the input and s_i, ṡ_i of the
    output, one group each."""
    from adherent_lite.mann.features import HEAD_LAYOUT, LAYOUT

    layouts = {layout.input_size: layout for layout in (LAYOUT, HEAD_LAYOUT)}
    if input_size not in layouts:
        raise ValueError(f"input_size must be {LAYOUT.input_size} or {HEAD_LAYOUT.input_size}; got {input_size}")
    layout = layouts[input_size]
    cols = lambda block, n: np.arange(n)[block].tolist()
    return {"x_std_groups": [cols(layout.x[b], layout.input_size) for b in ("s_prev", "s_dot_prev")],
            "y_std_groups": [cols(layout.y[b], layout.output_size) for b in ("s", "s_dot")]}


def joint_residual(input_size: int) -> list[list[int]]:
    """The ``residual`` pairs of :class:`~adherent_lite.mann.model.MANN` that make the network predict
    s_i − s_{i−1}: (column of s_i in the output, column of s_{i−1} in the input), per joint."""
    g = joint_std_groups(input_size)
    return [[yc, xc] for yc, xc in zip(g["y_std_groups"][0], g["x_std_groups"][0])]


def joint_state_columns(input_size: int) -> np.ndarray:
    """Indices of s_{i−1} and ṡ_{i−1} in an input of Eq. (5.4.1) (137) or Eq. (6.3.1) (161)."""
    return np.concatenate(joint_std_groups(input_size)["x_std_groups"])


def noise_columns(which: str, input_size: int) -> np.ndarray | None:
    """The input columns ``train-mann --noise-on`` perturbs: ``"joints"`` s_{i−1} and ṡ_{i−1},
    ``"velocities"`` ṡ_{i−1}, ``"all"`` every input (None)."""
    if which == "all":
        return None
    groups = joint_std_groups(input_size)["x_std_groups"]
    return np.concatenate(groups) if which == "joints" else np.asarray(groups[1])
