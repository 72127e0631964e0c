"""Measurements on the simulated iCub that the book and the tests share (taught in book/06_push_recovery.ipynb).

:func:`push_response` is the damping probe of the joint control: the nominal robot stands at the
postural, a short horizontal push hits the base, and the base's forward displacement is recorded.
A lightly damped whole-body sway shows as a slowly decaying oscillation (explicit PD: damping ratio
about 0.03); the constraint motors of :mod:`adherent_lite.sim.joint_control` kill it in a few
hundred milliseconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adherent_lite.checks import as_array, as_positive


@dataclass(frozen=True)
class PushResponse:
    """Base displacement ``x`` (m, along the push, from the pre-push rest) at times ``t`` (s, 0 = push onset)."""

    t: np.ndarray
    x: np.ndarray
    push_duration: float
    fell: bool

    def first_peak(self) -> float:
        """Largest |x| within 1 s of the end of the push."""
        return float(np.abs(self.x[self.t <= self.push_duration + 1.0]).max())

    def residual(self, start: float = 2.0, end: float = 2.5) -> float:
        """Largest |x| between ``start`` and ``end`` s after the *end* of the push."""
        sel = (self.t >= self.push_duration + start) & (self.t <= self.push_duration + end)
        return float(np.abs(self.x[sel]).max())


def push_response(joint_control=None, force=(50.0, 0.0, 0.0), duration: float = 0.1, horizon: float = 2.6,
                  settle: float = 2.0, link: str = "root_link", solver_iterations: int = 10) -> PushResponse:
    """Push the standing nominal robot (postural s_bar_0, zero joint references) and record the base motion.

    ``force`` (N, inertial frame) for ``duration`` s on ``link`` after ``settle`` s of standing;
    recorded for ``horizon`` s after the end of the push, at 1 kHz. ``x`` is the base displacement
    projected on the horizontal direction of the force.
    """
    from adherent_lite.sim.posture import postural_configuration
    from adherent_lite.sim.icub_sim import ICubSim

    force = as_array(force, (3,), "force")
    direction = np.r_[force[:2], 0.0]
    if np.linalg.norm(direction) < 1e-9:
        raise ValueError(f"force must have a horizontal component; got {force.tolist()}")
    direction /= np.linalg.norm(direction)
    duration, horizon, settle = (as_positive(duration, "duration"), as_positive(horizon, "horizon"),
                                 as_positive(settle, "settle", allow_zero=True))
    sim = ICubSim(joint_control=joint_control, solver_iterations=solver_iterations)
    try:
        s0 = postural_configuration(sim.robot)
        sim.reset(joint_positions=s0)
        sim.set_joint_references(s0)
        sim.step(int(round(settle * 1000)))
        rest = sim.base_pose()[:3, 3]
        sim.apply_force(link, force, duration)
        n = int(round((duration + horizon) * 1000))
        x = np.empty(n)
        for k in range(n):
            sim.step()
            x[k] = (sim.base_pose()[:3, 3] - rest) @ direction
        fell = bool(sim.links_touching_ground())
    finally:
        sim.close()
    return PushResponse(np.arange(1, n + 1) * 1e-3, x, duration, fell)
