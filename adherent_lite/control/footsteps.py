"""Footstep plans: contacts with activation times, and the support phases they imply (thesis §6.1.1).

Taught in ``book/03_lip_zmp_dcm.ipynb``.

A :class:`Footstep` is one contact of one foot on flat ground: planar position, yaw, and the
interval [t_on, t_off) during which it is active (t_off = inf for a foot's final contact).
:func:`contact_schedule` checks a whole plan and splits the time line into alternating
double-support (two active contacts) and single-support (one active contact) phases::

    DS₀ | SS₁ | DS₁ | SS₂ | ... | SS_M | DS_M (final, unbounded)

A valid plan starts and ends in double support, never has both feet in the air, never overlaps two
contacts of the same foot, and has a double support of positive duration between any two single
supports (the DCM planner of §6.1.1 smooths every support transfer with a DS polynomial).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from adherent_lite.checks import as_array, as_choice, as_count, as_planar, as_positive, as_scalar

FEET = ("left", "right")

__all__ = ["FEET", "Footstep", "Phase", "ContactSchedule", "contact_schedule", "straight_walk"]


@dataclass(frozen=True)
class Footstep:
    """One flat-ground contact: ``foot`` ("left"/"right"), planar ``position`` (x, y) [m] of the sole
    frame, ``yaw`` [rad], active from ``t_on`` to ``t_off`` [s] (``t_off = inf`` for a final contact).

    >>> Footstep(foot="left", position=(0.0, 0.08), yaw=0.0, t_on=0.0, t_off=1.6).xy
    array([0.  , 0.08])
    >>> Footstep(foot="middle", position=(0.0, 0.0))
    Traceback (most recent call last):
    ...
    ValueError: foot must be one of ('left', 'right'); got 'middle'
    """

    foot: str
    position: tuple[float, float]
    yaw: float = 0.0
    t_on: float = 0.0
    t_off: float = math.inf

    def __post_init__(self):
        as_choice(self.foot, "foot", FEET)
        pos = as_planar(self.position, "position")
        object.__setattr__(self, "position", (float(pos[0]), float(pos[1])))
        object.__setattr__(self, "yaw", as_scalar(self.yaw, "yaw"))
        t_on = as_scalar(self.t_on, "t_on")
        t_off = as_scalar(self.t_off, "t_off", allow_inf=True)
        if not t_off > t_on:
            raise ValueError(f"t_off must be later than t_on; got t_on = {t_on}, t_off = {t_off}")
        object.__setattr__(self, "t_on", t_on)
        object.__setattr__(self, "t_off", t_off)

    @property
    def xy(self) -> np.ndarray:
        """Planar position as a (2,) array."""
        return np.array(self.position)

    def active(self, t) -> np.ndarray:
        """True where t_on <= t < t_off."""
        t = as_array(t, (...,), "t")
        return (t >= self.t_on) & (t < self.t_off)


@dataclass(frozen=True)
class Phase:
    """A support phase: ``kind`` "DS" or "SS", time interval [t_start, t_end), active ``contacts``
    (indices into :attr:`ContactSchedule.steps`; for DS ordered left, right)."""

    kind: str
    t_start: float
    t_end: float
    contacts: tuple[int, ...]

    @property
    def duration(self) -> float:
        return self.t_end - self.t_start


@dataclass(frozen=True)
class ContactSchedule:
    """A validated footstep plan: the ``steps`` as given and the alternating support ``phases``."""

    steps: tuple[Footstep, ...]
    phases: tuple[Phase, ...]

    @property
    def t_start(self) -> float:
        return self.phases[0].t_start

    @property
    def single_supports(self) -> tuple[Phase, ...]:
        return tuple(p for p in self.phases if p.kind == "SS")

    def foot_contacts(self, foot: str) -> tuple[int, ...]:
        """Indices of ``foot``'s contacts, in time order."""
        as_choice(foot, "foot", FEET)
        idx = [i for i, s in enumerate(self.steps) if s.foot == foot]
        return tuple(sorted(idx, key=lambda i: self.steps[i].t_on))

    def midpoint(self, phase: Phase) -> np.ndarray:
        """Midpoint of the contacts of a double-support phase (e.g. the initial or final feet)."""
        return np.mean([self.steps[i].xy for i in phase.contacts], axis=0)


def contact_schedule(steps: Sequence[Footstep]) -> ContactSchedule:
    """Validate a footstep plan and split it into support phases (see the module docstring).

    Raises TypeError for items that are not :class:`Footstep`, and ValueError naming the offending
    contacts for: an empty plan, overlapping contacts of one foot, a plan that does not start in
    double support (both feet down at the earliest t_on) or does not end in double support (each
    foot's last contact must have t_off = inf), a flight phase (no foot down), a support transfer
    without double support, or a plan without any step.

    >>> plan = contact_schedule([
    ...     Footstep("left", (0.0, 0.08), t_on=0.0, t_off=1.6),
    ...     Footstep("right", (0.0, -0.08), t_on=0.0, t_off=0.8),
    ...     Footstep("right", (0.2, -0.08), t_on=1.2),
    ...     Footstep("left", (0.2, 0.08), t_on=2.0)])
    >>> [(p.kind, p.t_start, p.t_end) for p in plan.phases]
    [('DS', 0.0, 0.8), ('SS', 0.8, 1.2), ('DS', 1.2, 1.6), ('SS', 1.6, 2.0), ('DS', 2.0, inf)]
    """
    if isinstance(steps, Footstep) or not isinstance(steps, Sequence):
        raise TypeError(f"steps must be a sequence of Footstep; got {type(steps).__name__}")
    steps = tuple(steps)
    if not steps:
        raise ValueError("steps must contain at least the two initial contacts; got an empty plan")
    for i, s in enumerate(steps):
        if not isinstance(s, Footstep):
            raise TypeError(f"steps[{i}] must be a Footstep; got {type(s).__name__}")

    def describe(i: int) -> str:
        s = steps[i]
        return f"steps[{i}] ({s.foot}, t_on={s.t_on:g}, t_off={s.t_off:g})"

    t0 = min(s.t_on for s in steps)
    for foot in FEET:
        idx = sorted((i for i, s in enumerate(steps) if s.foot == foot), key=lambda i: steps[i].t_on)
        if not idx:
            raise ValueError(f"the plan has no contact for the {foot} foot; it must start in double support")
        if steps[idx[0]].t_on != t0:
            raise ValueError(
                f"the plan must start in double support: both feet down at t = {t0:g}, "
                f"but the first {foot} contact is {describe(idx[0])}"
            )
        for a, b in zip(idx, idx[1:]):
            if not steps[b].t_on > steps[a].t_off:
                raise ValueError(
                    f"overlapping contacts of the {foot} foot: {describe(a)} and {describe(b)}; "
                    "a foot must lift off before it touches down again"
                )
        if math.isfinite(steps[idx[-1]].t_off):
            raise ValueError(
                f"the plan must end in double support: the last {foot} contact {describe(idx[-1])} "
                "must have t_off = inf"
            )

    times = sorted({s.t_on for s in steps} | {s.t_off for s in steps if math.isfinite(s.t_off)})
    phases: list[Phase] = []
    for k, start in enumerate(times):
        end = times[k + 1] if k + 1 < len(times) else math.inf
        active = tuple(sorted((i for i, s in enumerate(steps) if s.t_on <= start < s.t_off),
                              key=lambda i: FEET.index(steps[i].foot)))
        if not active:
            raise ValueError(f"flight phase: no foot is in contact during [{start:g}, {end:g})")
        kind = "DS" if len(active) == 2 else "SS"
        if phases and phases[-1].kind == kind:
            raise ValueError(
                f"support transfer without double support at t = {start:g}: "
                f"{' and '.join(describe(i) for i in set(phases[-1].contacts) ^ set(active))} "
                "switch instantaneously; leave a double-support phase of positive duration"
            )
        phases.append(Phase(kind, start, end, active))
    if len(phases) < 3:
        raise ValueError("the plan has no step (no single-support phase); add at least one footstep")
    return ContactSchedule(steps, tuple(phases))


def straight_walk(n_steps: int, *, step_length=0.1, step_width=0.16, ss_duration=0.8, ds_duration=0.4,
                  initial_ds_duration=None, first_foot="right", start=(0.0, 0.0)) -> list[Footstep]:
    """A straight-line footstep plan along +x: ``n_steps`` swings alternating feet, the last one closing the feet.

    The feet start side by side, ``step_width`` apart around ``start``; swing i (1-based) lands
    ``i * step_length`` ahead of the start, except the last, which lands beside the other foot.
    Single supports last ``ss_duration``, double supports ``ds_duration`` (the first one
    ``initial_ds_duration``, default ``ds_duration``).

    >>> [(s.foot, s.position, s.t_on, s.t_off) for s in straight_walk(2, ss_duration=1.0, ds_duration=0.5)]
    [('left', (0.0, 0.08), 0.0, 2.0), ('left', (0.1, 0.08), 3.0, inf), ('right', (0.0, -0.08), 0.0, 0.5), ('right', (0.1, -0.08), 1.5, inf)]
    """
    n_steps = as_count(n_steps, "n_steps")
    as_choice(first_foot, "first_foot", FEET)
    ss_duration, ds_duration = as_positive(ss_duration, "ss_duration"), as_positive(ds_duration, "ds_duration")
    t0_ds = ds_duration if initial_ds_duration is None else as_positive(initial_ds_duration, "initial_ds_duration")
    x0, y0 = as_planar(start, "start")
    step_length = as_scalar(step_length, "step_length")
    half = 0.5 * as_scalar(step_width, "step_width")
    side = {"left": half, "right": -half}
    contacts = {foot: [[x0, 0.0, math.inf]] for foot in FEET}
    t, foot = float(t0_ds), first_foot
    for i in range(1, n_steps + 1):
        contacts[foot][-1][2] = t
        x = float(x0 + (i if i < n_steps else i - 1) * step_length)
        contacts[foot].append([x, t + ss_duration, math.inf])
        t += ss_duration + ds_duration
        foot = "left" if foot == "right" else "right"
    return [Footstep(f, (x, float(y0 + side[f])), 0.0, a, b) for f in FEET for x, a, b in contacts[f]]
