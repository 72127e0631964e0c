"""The crouch button (thesis §6.3.2, "User input processing"): a desired future head trajectory H*
and its blending with the network's prediction, Eq. (5.4.3) with τ_H = 1.5.

Taught in ``book/10_crouching.ipynb`` (planned; ``adherent-lite chapters`` lists the chapters written so far).

The crouching MANN (161 inputs, 113 outputs: :data:`~adherent_lite.mann.features.HEAD_LAYOUT`)
carries a head block H of 12 points h = [ᴮx_hˣ, ᴵx_hᶻ] (:mod:`adherent_lite.mann.head`) in its
input. The user's third input, a button, asks for crouching or upright walking:

1. **Desired H*** (:func:`desired_head_trajectory`): constant over the r = 6 points of the 1 s
   future window: the nominal upright h, or the upright h shifted by the average crouched −
   upright difference of the retargeted dataset (:class:`HeadTargets`; from
   :meth:`adherent_lite.mann.dataset.MannDataset.head_targets`, or the thesis' Table 6.4 numbers
   :data:`THESIS_HEAD_TARGETS`).
2. **Blending** (:func:`blend_head`): H_{i+1} ← Ψ(H_{i+1}, H*, t, τ_H), Eq. (5.4.3), t equally spaced
   in [0, 1]: the first future point keeps the network's prediction, the last takes the button's.
   Blending instead of feeding H* directly keeps the network's input changing gradually when the
   button is pressed, as in the data, where a transition takes at least 0.5 s.
3. **The input window** (:func:`head_window`): the past and current points come from the
   generated motion itself (h of the frames −50, −40, …, 0), the future ones from step 2.

>>> targets = HeadTargets(upright=(-0.06, 0.86), crouched=(-0.18, 0.71))
>>> desired_head_trajectory(True, targets)[0].tolist()
[-0.18, 0.71]
>>> blend_head(desired_head_trajectory(False, targets), desired_head_trajectory(True, targets))[:, 1].round(4).tolist()
[0.86, 0.8466, 0.8221, 0.7903, 0.7527, 0.71]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adherent_lite.checks import as_array, as_positive

TAU_H = 1.5
"""Responsiveness of the head blending, τ_H of thesis §6.3.2 (Eq. 5.4.3)."""
N_FUTURE = 6
"""r = 6 future points of the 1 s window (1/6 s apart), as for P*, D*, V*."""
N_PAST = 6
"""Past and current points of the 12-point window (frames −50 … 0)."""


@dataclass(frozen=True)
class HeadTargets:
    """Nominal h = [ᴮx_hˣ, ᴵx_hᶻ] (m) of upright and of crouched walking, what the button asks for."""

    upright: tuple[float, float]
    crouched: tuple[float, float]

    def __post_init__(self):
        for name in ("upright", "crouched"):
            value = as_array(getattr(self, name), (2,), name)
            object.__setattr__(self, name, tuple(float(v) for v in value))

    @property
    def difference(self) -> tuple[float, float]:
        """crouched − upright (Table 6.4 prints upright − crouched: the other sign)."""
        return tuple(c - u for c, u in zip(self.crouched, self.upright))

    @classmethod
    def from_dataset(cls, dataset) -> HeadTargets:
        """The averages of a crouching :class:`~adherent_lite.mann.dataset.MannDataset` (its train split)."""
        targets = dataset.head_targets()
        return cls(upright=targets["upright"], crouched=targets["upright"] + targets["difference"])

    def to_dict(self) -> dict:
        """Plain lists, for a model's metadata (``HeadTargets(**d)`` reads it back)."""
        return {"upright": list(self.upright), "crouched": list(self.crouched)}


THESIS_HEAD_TARGETS = HeadTargets(upright=(-0.0643, 0.8592), crouched=(-0.0643 - 0.1147, 0.8592 - 0.1500))
"""Thesis Table 6.4 (left): upright h of the retargeted forward walk, shifted by its crouching difference."""


def check_crouch(crouch) -> bool:
    """The crouch button as a bool; TypeError for anything but True/False."""
    if not isinstance(crouch, (bool, np.bool_)):
        raise TypeError(f"crouch must be True or False (the button); got {crouch!r}")
    return bool(crouch)


def desired_head_trajectory(crouch, targets: HeadTargets, n_points: int = N_FUTURE) -> np.ndarray:
    """H* (n_points, 2): ``targets.crouched`` (``crouch``) or ``targets.upright`` at every future point."""
    if not isinstance(targets, HeadTargets):
        raise TypeError(f"targets must be a HeadTargets; got {type(targets).__name__}")
    if not isinstance(n_points, (int, np.integer)) or n_points < 1:
        raise ValueError(f"n_points must be a positive integer; got {n_points!r}")
    h = targets.crouched if check_crouch(crouch) else targets.upright
    return np.tile(np.array(h), (int(n_points), 1))


def blend_head(predicted, desired, tau: float = TAU_H) -> np.ndarray:
    """Ψ(H, H*, t, τ_H) = diag(1 − t^τ) H + diag(t^τ) H*, Eq. (5.4.3), on (r, 2) future head points:
    the network's ``predicted`` and the button's ``desired``; t = r values equally spaced in [0, 1]."""
    H = as_array(predicted, ("r", 2), "predicted")
    H_star = as_array(desired, H.shape, "desired")
    w = np.linspace(0.0, 1.0, H.shape[0])[:, None] ** as_positive(tau, "tau")
    return (1.0 - w) * H + w * H_star


def head_window(past, predicted, crouch, targets: HeadTargets, tau: float = TAU_H) -> np.ndarray:
    """The (12, 2) head block H_i of the generator's input (Eq. 6.3.1): ``past`` (6, 2), the h of the
    generated frames −50 … 0, then :func:`blend_head` of the network's ``predicted`` (6, 2) future
    and the button's :func:`desired_head_trajectory`. Flatten with
    :meth:`~adherent_lite.mann.features.FeatureLayout.flatten` into ``x[HEAD_LAYOUT.x["H"]]``."""
    past = as_array(past, (N_PAST, 2), "past")
    future = blend_head(as_array(predicted, (N_FUTURE, 2), "predicted"),
                        desired_head_trajectory(crouch, targets), tau)
    return np.vstack([past, future])
