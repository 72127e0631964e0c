"""Configuration of the push-recovery environment (thesis §4.1.3, Tables 4.1-4.3): episode, randomization, posture.

Taught in book/06_push_recovery.ipynb.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from adherent_lite.envs import rewards as rw
from adherent_lite.envs.pushes import PUSH_LINKS, PUSH_MAGNITUDE
from adherent_lite.sim.joint_control import DEFAULT_PD_GAINS, JointControl
from adherent_lite.sim.posture import POSTURAL, postural_configuration  # noqa: F401  (re-exported: envs API)
from adherent_lite.sim.world import PHYSICS_DT

ACTION_REPEAT = 40
"""Physics steps per agent step: the agent runs at 25 Hz (physics and joint control at 1 kHz)."""
AGENT_DT = PHYSICS_DT * ACTION_REPEAT
MAX_JOINT_VELOCITY = np.pi
"""Bound of the reference joint velocities (rad/s): 180 deg/s (§4.2.1)."""

DEFAULT_GAINS = DEFAULT_PD_GAINS
"""Explicit PD gains (Kp Nm/rad, Kd Nm s/rad) per joint group (see :mod:`adherent_lite.sim.joint_control`).

With ``joint_control="damped"`` (default) they drive the arms and the locked joints, while legs and
torso use constraint-based motors; with ``"explicit_pd"`` they drive every joint (the first version
of this environment, whose whole-body sway had a damping ratio of about 0.03)."""

JOINT_CONTROLS = ("damped", "explicit_pd")
"""Values of :attr:`PushRecoveryConfig.joint_control`."""


@dataclass
class PushRecoveryConfig:
    """All knobs of :class:`PushRecoveryEnv` (defaults: thesis §4.1.3). Times in s, angles in rad.

    ``reference_window`` (ours; None: the thesis' pure integration of the actions, Fig. 4.1): at every
    agent step, clamp the integrated joint position references of the controlled joints to the
    measured positions ± this many rad before adding the new action (an anti-windup). The policy does
    not observe its references; where a joint cannot follow them (both feet on the ground close a
    kinematic loop, and the motors' torques saturate) a small steady action winds them up by tens of
    degrees, unseen, until the stance gives way. The thesis' stiff 1 kHz PIDs keep the references on
    the joints, so there a window of 0.35 rad (20 deg) would never act.
    """

    episode_length: float = 150.0
    pushes: bool = True
    push_magnitude: float = PUSH_MAGNITUDE
    push_duration: float = 0.2
    push_mean_interval: float = 5.0
    push_link: str = "root_link"
    randomize: bool = True
    mass_std: float = 0.2
    friction_range: tuple[float, float] = (0.5, 3.0)
    delay_range: tuple[float, float] = (0.0, 0.020)
    friction: float = 1.0
    delay: float = 0.0
    joint_position_std: float = float(np.deg2rad(10.0))
    joint_velocity_std: float = float(np.deg2rad(90.0))
    initial_clearance: float = 0.02
    gains: dict = field(default_factory=lambda: dict(DEFAULT_GAINS))
    joint_control: str = "damped"
    solver_iterations: int = 10
    reward_epsilon: float = rw.DEFAULT_EPSILON
    torque_reading: str = "rms"
    reference_window: float | None = None
    render_width: int = 320
    render_height: int = 240

    def __post_init__(self):
        for name in ("episode_length", "push_duration", "push_mean_interval", "render_width", "render_height",
                     "solver_iterations"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float, np.integer, np.floating)) and np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0; got {v!r}")
        for name in ("push_magnitude", "mass_std", "friction", "delay", "joint_position_std",
                     "joint_velocity_std", "initial_clearance"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float, np.integer, np.floating)) and np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0; got {v!r}")
        for name in ("friction_range", "delay_range"):
            lo, hi = (float(x) for x in getattr(self, name))
            if not (0 <= lo <= hi and np.isfinite(hi)):
                raise ValueError(f"{name} must be (low, high) with 0 <= low <= high; got {getattr(self, name)!r}")
        if max(self.delay, self.delay_range[1]) > 1.0:
            raise ValueError("delays are in seconds and must be <= 1 s")
        if self.push_mean_interval < self.push_duration:
            raise ValueError("push_mean_interval must be >= push_duration")
        if not 0 < self.reward_epsilon < 1:
            raise ValueError(f"reward_epsilon must be in (0, 1); got {self.reward_epsilon}")
        unknown = set(self.gains) - set(DEFAULT_GAINS)
        if unknown:
            raise ValueError(f"gains has unknown groups {sorted(unknown)}; expected {sorted(DEFAULT_GAINS)}")
        self.gains = {**DEFAULT_GAINS, **{k: (float(v[0]), float(v[1])) for k, v in self.gains.items()}}
        if any(kp < 0 or kd < 0 for kp, kd in self.gains.values()):
            raise ValueError(f"gains must be >= 0; got {self.gains}")
        self.push_link = PUSH_LINKS.get(self.push_link, self.push_link)
        if self.torque_reading not in rw.TORQUE_READINGS:
            raise ValueError(f"torque_reading must be one of {list(rw.TORQUE_READINGS)}; got {self.torque_reading!r}")
        w = self.reference_window
        if w is not None and not (isinstance(w, (int, float, np.integer, np.floating)) and np.isfinite(w) and w > 0):
            raise ValueError(f"reference_window must be None or a finite number > 0 (rad); got {w!r}")
        if self.joint_control not in JOINT_CONTROLS:
            raise ValueError(f"joint_control must be one of {list(JOINT_CONTROLS)}; got {self.joint_control!r}")

    def make_joint_control(self) -> JointControl:
        """The :class:`~adherent_lite.sim.JointControl` this config asks for (``gains`` for its explicit-PD groups)."""
        if self.joint_control == "explicit_pd":
            return JointControl.explicit_pd(self.gains)
        return JointControl(pd_gains=self.gains)
