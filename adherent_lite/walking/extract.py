"""From a generated (or retargeted) whole-body trajectory to the controller's inputs (thesis §6.2, Fig. 6.1).

Taught in ``book/09_adherent_walking.ipynb``.

* :func:`extract_footsteps` — the **footstep extractor**: a new footstep each time the support foot
  of the trajectory changes, with the planar position and yaw of that foot's sole (flat ground).
  Support switch j at time a_j (foot F_j becomes the support) gives a double support
  [a_j − ds/2, a_j + ds/2): F_j touches down at a_j − ds/2 and the previous support foot lifts off
  at a_j + ds/2 (F_j itself lifted ds/2 after the trajectory last gave the support to the other
  foot). The trajectory is preceded by ``initial_ds`` seconds of standing.
  **Merge rule**: a step whose landing lies less than ``min_step`` metres *and* ``min_yaw`` radians
  from that foot's previous contact is not a step (generators step in place when stopping, and the
  support foot may flicker between two nearly coincident feet): the foot stays down and its previous
  contact is extended. A swing shorter than ``ds`` is merged the same way;
  the footstep is then the next support switch that passes both tests.
* :class:`PosturalExtractor` — the **postural extractor**: the 60 Hz joint positions interpolated
  by a C² cubic spline (``scipy.interpolate.CubicSpline``), evaluated at the control instants, with
  its derivative as the velocity reference; held constant outside the trajectory.
* :func:`scale_footsteps` — **trajectory scaling** of §6.4.3: every swing's displacement scaled by
  c_f (Eq. 6.4.1, f̄ = c_f f) and time stretched by 1/c_v, so that the speed becomes
  v̄ = c_v c_f v (Eq. 6.4.2).
"""

from __future__ import annotations

import math

import numpy as np

from adherent_lite.checks import as_array, as_positive
from adherent_lite.control import Footstep
from adherent_lite.control.footsteps import FEET

__all__ = ["extract_footsteps", "PosturalExtractor", "scale_footsteps", "scale_factor"]


def scale_factor(value, name: str) -> float:
    """A trajectory scaling factor in (0, 1] (c_v or c_f of §6.4.3); ValueError naming ``name`` otherwise."""
    value = as_positive(value, name)
    if value > 1.0:
        raise ValueError(f"{name} must be in (0, 1] (1 = nominal, thesis §6.4.3); got {value}")
    return value


def extract_footsteps(t, support_foot, sole_poses, *, ds_duration=0.2, initial_ds=1.0, min_step=0.01,
                      min_yaw=np.radians(3.0)) -> list[Footstep]:
    """Footstep plan from a trajectory's support foot (see the module docstring for the rules).

    ``t`` (N,) frame times [s]; ``support_foot`` (N,) "left"/"right"; ``sole_poses`` a dict
    ``{"left": (N, 4, 4), "right": (N, 4, 4)}`` of the soles' world poses. Times in the plan start at 0
    (the first frame at ``initial_ds``). Raises ValueError for an empty or inconsistent input.

    >>> t = np.arange(0, 1.0, 0.1)
    >>> support = ["left"] * 5 + ["right"] * 5
    >>> H = np.tile(np.eye(4), (10, 1, 1)); H[5:, 0, 3] = 0.2  # the right foot moves 20 cm
    >>> Hl = np.tile(np.eye(4), (10, 1, 1)); Hl[:, 1, 3] = 0.1
    >>> [(s.foot, s.position, s.t_on) for s in extract_footsteps(t, support, {"left": Hl, "right": H})]
    [('left', (0.0, 0.1), 0.0), ('right', (0.0, 0.0), 0.0), ('right', (0.2, 0.0), 1.4)]
    """
    t = as_array(t, ("N",), "t")
    if len(t) < 2:
        raise ValueError(f"t must hold at least 2 frames; got {len(t)}")
    support = np.asarray(support_foot)
    if support.shape != t.shape or not np.isin(support, FEET).all():
        raise ValueError(f"support_foot must be {len(t)} entries of {FEET}; got shape {support.shape}")
    poses = {f: as_array(sole_poses[f], (len(t), 4, 4), f"sole_poses[{f!r}]") for f in FEET}
    ds = as_positive(ds_duration, "ds_duration")
    t0 = as_positive(initial_ds, "initial_ds", allow_zero=True)
    tau = t - t[0] + t0

    def planar(foot, i):
        H = poses[foot][i]
        return (float(H[0, 3]), float(H[1, 3])), math.atan2(H[1, 0], H[0, 0])

    contacts = {f: [[*planar(f, 0), 0.0, math.inf]] for f in FEET}  # [position, yaw, t_on, t_off]
    previous = tau[0]  # the last accepted support switch (the start)
    latest = tau[0]  # the last support switch of the trajectory, accepted or merged
    for i in range(1, len(t)):
        if support[i] == support[i - 1]:
            continue
        foot, a = support[i], tau[i]
        (x, y), yaw = planar(foot, i)
        last = contacts[foot][-1]
        lift = max(previous, latest if support[i - 1] != foot else previous) + ds / 2
        latest = a
        tiny = math.hypot(x - last[0][0], y - last[0][1]) < min_step and abs(_wrap(yaw - last[1])) < min_yaw
        if tiny or a - ds / 2 - lift < ds:
            continue  # merged: the foot stays down
        last[3] = lift  # lift-off once the other foot has taken the support
        contacts[foot].append([(x, y), yaw, a - ds / 2, math.inf])
        previous = a
    return [Footstep(f, pos, yaw, t_on, t_off) for f in FEET for pos, yaw, t_on, t_off in contacts[f]]


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


class PosturalExtractor:
    """Joint references at any instant from frames at 60 Hz (thesis §6.2, "Postural Extractor").

    ``t`` (N,) frame times [s], ``joints`` (N, n). :meth:`at` returns (s, ṡ) of the C² cubic spline
    through the frames (``scipy.interpolate.CubicSpline``, not-a-knot), held at the ends.

    >>> ext = PosturalExtractor([0.0, 1.0, 2.0], [[0.0], [1.0], [2.0]])
    >>> [a.round(6).tolist() for a in ext.at(0.5)]
    [[0.5], [1.0]]
    """

    def __init__(self, t, joints):
        from scipy.interpolate import CubicSpline

        self.t = as_array(t, ("N",), "t")
        self.joints = as_array(joints, (len(self.t), "n"), "joints")
        if len(self.t) < 2 or np.any(np.diff(self.t) <= 0):
            raise ValueError("t must hold at least 2 strictly increasing frame times")
        self._spline = CubicSpline(self.t, self.joints, axis=0)
        self._velocity = self._spline.derivative()

    def at(self, t) -> tuple[np.ndarray, np.ndarray]:
        """(s, ṡ) at time ``t`` (scalar or (M,)); before/after the frames: the first/last frame, at rest."""
        t = np.asarray(t, dtype=float)
        tc = np.clip(t, self.t[0], self.t[-1])
        outside = np.asarray((t < self.t[0]) | (t > self.t[-1]))
        return self._spline(tc), np.where(outside[..., None], 0.0, self._velocity(tc))


def scale_footsteps(steps, speed_scale, step_scale) -> list[Footstep]:
    """Footsteps scaled as in thesis §6.4.3 (Eqs. 6.4.1–6.4.2): c_f = ``step_scale``, c_v = ``speed_scale``.

    Each contact's displacement from the previous contact of the same foot is multiplied by c_f (yaw
    changes are kept: the direction of walking is the user's); every time is divided by c_v. The
    step length becomes c_f f and, with durations 1/c_v longer, the speed c_v c_f v.

    >>> from adherent_lite.control import straight_walk
    >>> scaled = scale_footsteps(straight_walk(2, step_length=0.2), speed_scale=0.5, step_scale=0.5)
    >>> [(s.foot, s.position[0], round(s.t_on, 6)) for s in scaled]
    [('left', 0.0, 0.0), ('left', 0.1, 4.8), ('right', 0.0, 0.0), ('right', 0.1, 2.4)]
    """
    c_v, c_f = scale_factor(speed_scale, "speed_scale"), scale_factor(step_scale, "step_scale")
    steps = list(steps)
    if not steps:
        raise ValueError("steps must not be empty (a footstep plan needs both feet's initial contacts)")
    out = []
    for foot in FEET:
        mine = sorted((s for s in steps if s.foot == foot), key=lambda s: s.t_on)
        prev_old = prev_new = None
        for s in mine:
            p = s.xy if prev_old is None else prev_new + c_f * (s.xy - prev_old)
            out.append(Footstep(foot, tuple(p), s.yaw, s.t_on / c_v, s.t_off / c_v))
            prev_old, prev_new = s.xy, p
    return out
