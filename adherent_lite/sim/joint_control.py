"""Low-level joint position control of the simulated iCub at 1 kHz, well damped (taught in book/06_push_recovery.ipynb).

Why not plain explicit PD: an explicit PD at 1 kHz is stable only while ``dt * lambda_max(M^-1 D) < 2``
(M the joint block of the inverse free-floating mass matrix, D the damping gains), and the light distal
links (feet, hands) cap D at about 3 Nm s/rad. With that damping the whole-body sway of the standing
robot (about 1.25 Hz) has a damping ratio of about 0.03: a 50 N x 0.1 s push on the base leaves 40-50 %
of its first sway peak 2 s later, and every landing, exploration step or push rings for seconds.
Raising Kd to 20-40 on hips, knees and torso makes the explicit PD unstable.

What we use (measured in ``tests/test_sim.py`` and the notebook): PyBullet's **constraint-based
position motors** (``POSITION_CONTROL``) on the legs and the torso. Each motor is one row of the
contact solver that asks the joint to reach, within the step, the velocity
``s_dot_ref + position_gain * (s_ref - s) / dt`` (with ``velocity_gain`` = 1), with an impulse
bounded by the joint's torque limit. Being implicit, it is stable at any stiffness and damps the
sway: after the same push, under 1 % of the first peak is left 2 s later, and the first peak is
5x smaller. The price is solver work: ~0.25 ms per physics step against ~0.13 ms (15 motor rows
besides the 8 contact points). The arms' controlled joints and the locked joints (wrists, neck)
keep explicit PD (light links, no whole-body mode to damp), which saves a third of the motor rows.
Joint torques are limited to the URDF's ``effort`` where it gives a real one (legs: 37-55.5 Nm; the
model's 50000 on torso and arms means "no limit", replaced by :data:`UNLIMITED_TORQUE`).

``JointControl.explicit_pd()`` restores the previous controller on every joint, for comparisons.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from adherent_lite.sim.world import load_pybullet

GROUPS = ("legs", "torso", "arms", "locked")
"""Joint groups: 12 leg joints, 3 torso joints, the 8 controlled arm joints (shoulders, elbows) and
the 9 locked joints (wrists, neck) that the push-recovery agent does not command."""

DEFAULT_PD_GAINS = {"legs": (600.0, 3.0), "torso": (600.0, 3.0), "arms": (100.0, 1.0), "locked": (30.0, 0.3)}
"""Explicit PD gains (Kp Nm/rad, Kd Nm s/rad) per group, used for the groups not driven by motors.

With these gains ``dt * lambda_max(M^-1 D)`` peaks at about 1.1 over random configurations (stable;
2.4 with Kd = 8, where a dangling leg runs away)."""

UNLIMITED_TORQUE = 1000.0
"""Torque bound (Nm) of a motor whose URDF effort is a placeholder (>= this value)."""


@dataclass(frozen=True)
class JointControl:
    """How the 32 joints track their references.

    ``motor_groups`` use PyBullet's constraint-based position motors with ``position_gain`` and
    ``velocity_gain`` (PyBullet's ``positionGain``/``velocityGain``); the other groups use explicit PD
    with ``pd_gains[group] = (Kp, Kd)``. ``torque_limits`` bounds every joint by its URDF effort.
    """

    motor_groups: tuple[str, ...] = ("legs", "torso")
    position_gain: float = 0.1
    velocity_gain: float = 1.0
    pd_gains: dict = field(default_factory=lambda: dict(DEFAULT_PD_GAINS))
    torque_limits: bool = True

    def __post_init__(self):
        unknown = set(self.motor_groups) - set(GROUPS) | set(self.pd_gains) - set(GROUPS)
        if unknown:
            raise ValueError(f"unknown joint groups {sorted(unknown)}; expected a subset of {list(GROUPS)}")
        for name in ("position_gain", "velocity_gain"):
            v = getattr(self, name)
            if not (np.isfinite(v) and 0.0 <= v <= 1.0):
                raise ValueError(f"{name} must be in [0, 1] (PyBullet motor gain); got {v!r}")
        gains = {**DEFAULT_PD_GAINS, **{k: (float(v[0]), float(v[1])) for k, v in self.pd_gains.items()}}
        if any(not (np.isfinite(kp) and np.isfinite(kd) and kp >= 0 and kd >= 0) for kp, kd in gains.values()):
            raise ValueError(f"pd_gains must be finite and >= 0; got {gains}")
        object.__setattr__(self, "pd_gains", gains)
        object.__setattr__(self, "motor_groups", tuple(self.motor_groups))

    @classmethod
    def explicit_pd(cls, gains: dict | None = None, torque_limits: bool = False) -> "JointControl":
        """Explicit PD on every joint (the controller of the first push-recovery environment)."""
        return cls(motor_groups=(), pd_gains={**DEFAULT_PD_GAINS, **(gains or {})}, torque_limits=torque_limits)

    def replace(self, **changes) -> "JointControl":
        return dataclasses.replace(self, **changes)


def joint_groups(robot) -> list[str]:
    """The group (:data:`GROUPS`) of each joint, in ``robot.joint_names`` order."""
    controlled_arms = set(robot.groups["controlled"]) & set(robot.groups["arms"])
    out = []
    for name in robot.joint_names:
        if name in robot.groups["legs"]:
            out.append("legs")
        elif name in robot.groups["torso"]:
            out.append("torso")
        elif name in controlled_arms:
            out.append("arms")
        else:
            out.append("locked")
    return out


class JointController:
    """Applies a :class:`JointControl` to one robot body, once per physics step."""

    def __init__(self, cid: int, body, robot, control: JointControl):
        self._p, self._cid, self._body = load_pybullet(), cid, body.body
        self.control = control
        groups = np.array(joint_groups(robot))
        self.motor = np.isin(groups, control.motor_groups)
        effort = np.where(body.effort_limits < UNLIMITED_TORQUE, body.effort_limits, UNLIMITED_TORQUE)
        self.max_torque = effort if control.torque_limits else np.full(len(groups), UNLIMITED_TORQUE)
        self.kp = np.array([control.pd_gains[g][0] for g in groups])
        self.kd = np.array([control.pd_gains[g][1] for g in groups])
        joints = np.asarray(body.joints)
        self._all = joints.tolist()
        self._motor_joints = joints[self.motor].tolist()
        self._pd_joints = joints[~self.motor].tolist()
        self._pd_index = np.flatnonzero(~self.motor)
        self._motor_force = self.max_torque[self.motor].tolist()
        n_motor = len(self._motor_joints)
        self._motor_gains = ([control.position_gain] * n_motor, [control.velocity_gain] * n_motor)
        self.torques = np.zeros(len(groups))
        """Joint torques (Nm) of the latest physics step (motor torques as the solver applied them)."""
        self.positions = np.zeros(len(groups))
        self.velocities = np.zeros(len(groups))
        self._fresh = True
        self._recalled_applied = None

    def reset(self) -> None:
        """Forget the previous episode: the first step after a reset reports no motor torque yet."""
        self.torques = np.zeros_like(self.torques)
        self._fresh = True
        self._recalled_applied = None

    def memory(self) -> tuple:
        """What this controller carries from one step to the next (for simulator snapshots).

        That includes the torques the motors applied in the latest step, which the next step reports:
        PyBullet's ``restoreState`` does not restore them.
        """
        states = self._p.getJointStates(self._body, self._all, physicsClientId=self._cid)
        applied = np.fromiter((x[3] for x in states), float, len(states))
        return self.torques.copy(), self.positions.copy(), self.velocities.copy(), self._fresh, applied

    def recall(self, memory: tuple) -> None:
        """Go back to a :meth:`memory`."""
        torques, positions, velocities, self._fresh, applied = memory
        self.torques, self.positions, self.velocities = torques.copy(), positions.copy(), velocities.copy()
        self._recalled_applied = applied.copy()

    def apply(self, s_ref: np.ndarray, s_dot_ref: np.ndarray) -> None:
        """Read the joint state, set the motor targets and the explicit PD torques for the next step."""
        p, cid, body = self._p, self._cid, self._body
        states = p.getJointStates(body, self._all, physicsClientId=cid)
        q = np.fromiter((x[0] for x in states), float, len(states))
        v = np.fromiter((x[1] for x in states), float, len(states))
        applied = np.fromiter((x[3] for x in states), float, len(states))
        if self._recalled_applied is not None:
            applied, self._recalled_applied = self._recalled_applied, None
        self.positions, self.velocities = q, v
        torques = self.torques
        if self._motor_joints:
            m = self.motor
            p.setJointMotorControlArray(body, self._motor_joints, p.POSITION_CONTROL, targetPositions=s_ref[m],
                                        targetVelocities=s_dot_ref[m], forces=self._motor_force,
                                        positionGains=self._motor_gains[0], velocityGains=self._motor_gains[1],
                                        physicsClientId=cid)
            torques[m] = 0.0 if self._fresh else applied[m]  # what the motors applied during the previous step
            self._fresh = False
        if self._pd_joints:
            i = self._pd_index
            tau = self.kp[i] * (s_ref[i] - q[i]) + self.kd[i] * (s_dot_ref[i] - v[i])
            tau = np.clip(tau, -self.max_torque[i], self.max_torque[i])
            p.setJointMotorControlArray(body, self._pd_joints, p.TORQUE_CONTROL, forces=tau, physicsClientId=cid)
            torques[i] = tau
