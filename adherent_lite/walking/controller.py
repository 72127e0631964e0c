"""The ADHERENT control stack of thesis Fig. 6.1 below the trajectory generator, one 100 Hz step at a time.

Taught in ``book/09_adherent_walking.ipynb``.

:class:`WalkingController` holds the three layers of §6.2 for a fixed footstep plan:

1. **Trajectory optimization** — the DCM plan of the footsteps (Eqs. 6.1.1–6.1.3,
   :class:`~adherent_lite.control.DCMPlan`) and the swing-foot trajectories (Eqs. 6.1.4–6.1.6,
   :func:`~adherent_lite.control.plan_swing_feet`, 2.5 cm apex at 0.4 of the swing), sampled once
   on the control grid.
2. **Simplified model control** — the DCM instantaneous controller (Eq. 6.1.7) gives the desired
   ZMP, the ZMP-CoM controller (Eq. 6.1.9) the commanded CoM velocity, Euler-integrated into the
   CoM reference.
3. **Whole-body QP** (Eq. 6.2.2, :class:`~adherent_lite.control.wholebody_qp.WholeBodyQP`): feet and
   CoM hard, torso tilt and postural soft. Its joint velocities are integrated into the position
   references of the low-level joint control.

The measured quantities come from the robot: the ZMP from the feet's contact wrenches, the CoM and
its velocity from :class:`~adherent_lite.kinematics.Kinematics` on the measured (ᴵH_B, s, ν), and
the DCM ξ = x + ẋ/ω from them (Eq. 1.3.24).

**Legged odometry.** The controller works in the frame of the footstep plan: at the start of each
single support it shifts the measured base position by the planar offset between the stance foot's
planned and measured positions (:attr:`WalkingController.offset`, then held), as a robot without a
ground-truth base estimate does. Without it a foot that lands a few millimetres off its footstep
stays off, and the stance-foot hard task (Eq. 6.1.16, K 7.5) then fights the CoM task: measured,
on ten 10 cm backward steps, the feet drifted 5 cm from the plan and the commanded CoM 35 cm from
the measured one (7.5 × 5 cm ≈ 1.0 × 35 cm). Logged quantities are in the world frame.

**Feet in contact hold where they are** (``hold_contacts=True``): their SE(3) target is their
measured pose with zero velocity, so that a landing error of a few millimetres does not turn the
stance-foot task into a pull on the CoM task. Measured on 12 forward / 12 left steps at c_v 0.5,
c_f 0.6 (nominal joystick plan): maximum CoM error 2.3 / 6.4 cm without, 0.5 / 0.5 cm with; maximum
DCM error 1.7 / 4.1 cm without, 1.6 / 1.8 cm with.

**Walking height** (:attr:`Gains.com_lowering`, ours). The CoM reference starts at the measured
standing CoM and is lowered by 2 cm during the first second (a smooth C¹ ramp with its velocity as
feed-forward), and the LIP of the DCM plan uses the lowered height. Without it the MANN's human step
(17 cm from foot to foot at c_f = 0.6, as the thesis' 16.8 cm of Table 6.2; a swing foot moves twice
that) nearly straightens the trailing knee while the CoM is held at the standing height; lowered
too far, the stance ankle sits at its −35° pitch limit (the shank leans over the flat foot). Seven
walks (forward 18 s, left 21 s, backward 20 s, right 22 s, a mixed script with a turn 22 s, crouched
forward 26 s, upright → crouched → upright 26 s; c_v 0.5, c_f 0.6, the crouching MANN and the
chapter-8 MANN of the fifth fine-tuning stage):

======== ============================================ ======================================
lowering walks that succeed                             ankle at its limit (forward / mixed)
======== ============================================ ======================================
0        4 / 7 (left, right, mixed: QP infeasible,    0 % / 0 %
         the stance knee at its +4° limit)
1.5 cm   7 / 7                                        1 % / 10 %
2 cm     7 / 7                                        12 % / 23 %
3 cm     6 / 7 (mixed: QP infeasible at 13.5 s)       57 % / 72 %
======== ============================================ ======================================

2 cm is the default: with 1.5 cm, chapter 9's 29 s left walk with the chapter-8 model of the
sixth fine-tuning stage had a 2.5 cm CoM error transient at 19.8 s (1.1 cm with 2 cm). (3 cm was
the default before; an earlier model's forward walk had needed it.) The thesis keeps the
CoM height constant (Eq. 6.1.12b) and does not say at which height; ours starts from s̄₀ of
chapter 6, knees bent 30°.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adherent_lite.checks import as_array
from adherent_lite.control import DCMController, DCMPlan, ZMPCoMController, plan_swing_feet
from adherent_lite.control.wholebody_qp import FootTarget, QPGains, WholeBodyQP
from adherent_lite.mann.head import HEAD_FRAME

SOLE_FRAMES = {"left": "l_sole", "right": "r_sole"}
CHEST_UP = np.array([0.0, 1.0, 0.0])
"""The chest axis that is vertical when iCub's torso is upright (chest y; its z is frontal)."""


def smooth_step(u: float) -> float:
    """3u² − 2u³: from 0 at u = 0 to 1 at u = 1 with zero slope at both ends.

    >>> smooth_step(0.0), smooth_step(0.5), smooth_step(1.0)
    (0.0, 0.5, 1.0)
    """
    return u * u * (3.0 - 2.0 * u)


@dataclass(frozen=True)
class Gains:
    """Simplified-model gains (ADHERENT's k_dcm 1.1, K_CoM 4.0, K_ZMP 1.0), the time constant [s] of a
    first-order low-pass on the measured ZMP, and the swing foot (§6.1.1, 2.5 cm apex at 0.4).

    **The ZMP filter (0.1 s) is ours**, by measurement. Our position-controlled robot realizes the
    commanded CoM velocity within one control period, so the measured ZMP x − ẍ/ω² answers a ZMP
    error fed back by Eq. (6.1.9) one sample later with a gain of about K_ZMP / (ω² dt) (5.4 for
    K_ZMP = 1, ω² = g/h ≈ 18.5, dt = 0.01 s): the unfiltered sampled loop rings at 50 Hz. Measured
    while standing before the first step: the ZMP jumped between the outer edges of the two feet
    (std 9.4 cm, single-foot impacts of 770 N); with the filter, std 2.9 cm. Lowering K_ZMP to 0.15
    instead (the gain below 1) calms it too (std 2.8 cm, DCM error 0.5 cm on six forward steps at
    c_v 0.5, c_f 0.6) but loses fast walking: at c_v 1, c_f 0.6 the robot falls at the third step
    with K_ZMP 0.15, 0.3 or 0.5, and walks eight steps with K_ZMP 1 (filtered or not).

    **The torso task comes back gradually after a crouch** (``torso_return`` [s], ours): the thesis
    switches the task off while crouching (§6.3.2) and does not say how it returns. Switched on at
    once when the button is released, it pulls the still-leaning trunk upright within a few control
    periods (gain 10, weight 10) while the generated posture rises over about a second: measured on
    crouched forward walking released at 11 s (c_v 0.5, c_f 0.6), the head jumped 10 cm in 0.25 s,
    the stance hip and ankle reached their roll and pitch limits and the QP became infeasible 0.5 s
    after the release reached the robot. Its weight now returns along a smooth step
    (:meth:`WalkingController.torso_share`). Measured on that walk released at 9, 10, 11, 12 and
    13 s: switched at once, all five failed 0.5–4 s after the release, with at most one upright
    step; returning over 1 s, four of five still failed; over 1.5, 2 and 3 s all five walked on
    upright (4–5 steps each, to the end of the run). (Measured with the 2 cm walking height; with
    the earlier 3 cm, the same, except that all five failed with 1 s.)
    """

    dcm: float = 1.1
    com: float = 4.0
    zmp: float = 1.0
    zmp_filter: float = 0.1
    swing_height: float = 0.025
    apex_ratio: float = 0.4
    com_lowering: float = 0.02
    lowering_time: float = 1.0
    torso_return: float = 2.0


@dataclass
class StepLog:
    """What one control step measured and commanded (ground-plane components are (2,); ``head`` the
    (3,) world position of the head frame)."""

    com: np.ndarray
    com_desired: np.ndarray
    dcm: np.ndarray
    dcm_desired: np.ndarray
    zmp: np.ndarray
    zmp_desired: np.ndarray
    head: np.ndarray


class WalkingController:
    """The control stack for one footstep plan on a robot measured through ``kinematics``.

    ``steps`` a footstep plan (:class:`~adherent_lite.control.Footstep` list) on flat ground at height
    ``ground_z`` (the sole frames' height when standing); ``t`` (N,) the control instants (uniform,
    period ``dt``); ``com_height`` the LIP height; ``initial_com`` (3,) the measured CoM at the start;
    ``controlled`` the QP's joint indices, ``lower``/``upper`` the position limits; ``solver`` the QP
    solver; ``hold_contacts`` see the module docstring; ``height_offset`` (N,) [m] added to the CoM
    height reference at each control instant (default none). :meth:`step` maps the measured state at sample k to desired joint velocities.
    """

    def __init__(self, kinematics, steps, t, dt, com_height, initial_com, controlled, lower, upper, *,
                 ground_z=0.0, gains: Gains = Gains(), qp_gains: QPGains = QPGains(), solver="daqp",
                 hold_contacts=True, height_offset=None):
        self.hold_contacts = bool(hold_contacts)
        self.kin, self.dt, self.t = kinematics, dt, np.asarray(t, float)
        self.ground_z = float(ground_z)
        initial_com = np.asarray(initial_com, float)
        if not (0.0 <= gains.com_lowering < com_height) or not gains.lowering_time > 0.0:
            raise ValueError(f"gains.com_lowering must be in [0, com_height = {com_height:.3f}) m and "
                             f"gains.lowering_time > 0; got {gains.com_lowering}, {gains.lowering_time}")
        if not gains.torso_return >= 0.0:
            raise ValueError(f"gains.torso_return must be >= 0 s; got {gains.torso_return}")
        self.plan = DCMPlan(steps, com_height - gains.com_lowering, initial_com=initial_com[:2])
        self.ref = self.plan.sample(self.t)
        self.feet = plan_swing_feet(steps, self.t, height=gains.swing_height, apex_ratio=gains.apex_ratio)
        self.omega = self.plan.omega
        self.com_z = initial_com[2]
        self._lowering = (gains.com_lowering, gains.lowering_time)
        if height_offset is None:
            self._offset_z = self._offset_z_dot = np.zeros(len(self.t))
        else:
            self._offset_z = as_array(height_offset, (len(self.t),), "height_offset")
            self._offset_z_dot = np.gradient(self._offset_z, dt) if len(self.t) > 1 else np.zeros(1)
        self.dcm_controller = DCMController(self.omega, dt, kp=gains.dcm)
        self.zmp_com = ZMPCoMController(self.omega, dt, k_com=gains.com, k_zmp=gains.zmp)
        self.zmp_com.reset(initial_com[:2])
        self.qp = WholeBodyQP(kinematics, controlled, dt, lower, upper, torso_frame="chest", torso_up=CHEST_UP,
                              gains=qp_gains, solver=solver)
        self.last_zmp = self.last_raw = initial_com[:2].copy()
        self._zmp_alpha = dt / (gains.zmp_filter + dt)
        self.offset = np.zeros(2)
        self._stance = None
        self._torso_return = float(gains.torso_return)
        self._upright_since = -np.inf

    def _odometry(self, k: int) -> None:
        """At the first sample of a single support, offset ← planned − measured stance-foot position."""
        down = [f for f in ("left", "right") if self.feet[f].in_contact[k]]
        stance = down[0] if len(down) == 1 else None
        if stance is not None and stance != self._stance:
            measured = self.kin.frame_pose(SOLE_FRAMES[stance])[:2, 3] - self.offset
            self.offset = self.feet[stance].position[k, :2] - measured
        self._stance = stance

    def com_height(self, k: int) -> tuple[float, float]:
        """CoM height reference and its rate at sample k: the standing height lowered by
        ``com_lowering`` along the smooth step 3u² − 2u³, u = t / ``lowering_time`` (module docstring),
        plus ``height_offset[k]`` (e.g. a crouch, :func:`~adherent_lite.walking.simulate.simulate_walking`)."""
        drop, duration = self._lowering
        u = min(max(self.t[k] - self.t[0], 0.0) / duration, 1.0)
        return (self.com_z - drop * smooth_step(u) + self._offset_z[k],
                -drop * 6.0 * u * (1.0 - u) / duration + self._offset_z_dot[k])

    def torso_share(self, k: int, crouch: bool) -> float:
        """Share of the torso task's weight at sample k: 0 while ``crouch`` (thesis §6.3.2), then back
        to 1 along the smooth step 3u² − 2u³, u = (time since the release) / ``Gains.torso_return``."""
        if crouch:
            self._upright_since = np.inf
            return 0.0
        if self._upright_since == np.inf:
            self._upright_since = self.t[k]
        if self._torso_return <= 0.0:
            return 1.0
        return smooth_step(min(max(self.t[k] - self._upright_since, 0.0) / self._torso_return, 1.0))

    def foot_targets(self, k: int) -> list[FootTarget]:
        """The swing-foot planner's sole poses and mixed velocities at sample k, left then right."""
        out = []
        for foot in ("left", "right"):
            tr = self.feet[foot]
            H = np.eye(4)
            H[:3, :3] = tr.rotation[k]
            H[:3, 3] = tr.position[k] + [0.0, 0.0, self.ground_z]
            out.append(FootTarget(H, np.r_[tr.velocity[k], tr.angular_velocity[k]]))
        return out

    def step(self, k: int, H_base, s, nu, zmp, s_ref, s_dot_ref, crouch=False) -> tuple[np.ndarray, StepLog]:
        """Desired joint velocities (n,) at sample k from the measured state and ZMP (None: no contact).

        ``s_ref``, ``s_dot_ref`` the postural reference (n,); ``crouch`` switches the torso roll/pitch
        task off (thesis §6.3.2: it would hold the trunk upright against the crouched postural). Raises
        :class:`~adherent_lite.control.wholebody_qp.QPInfeasibleError` when the QP has no solution.
        """
        kin, ref = self.kin, self.ref
        H_base = np.array(H_base, dtype=float)
        H_base[:2, 3] += self.offset
        kin.update(H_base, s, nu)
        previous = self.offset
        self._odometry(k)
        if self.offset is not previous:
            H_base[:2, 3] += self.offset - previous
            kin.update(H_base, s, nu)
        com = kin.com()
        com_dot = kin.com_velocity()
        dcm = com[:2] + com_dot[:2] / self.omega  # Eq. (1.3.24)
        raw = self.last_raw if zmp is None else np.asarray(zmp, float)[:2] + self.offset  # plan frame
        self.last_raw = raw
        zmp = self.last_zmp + self._zmp_alpha * (raw - self.last_zmp)  # first-order low-pass
        self.last_zmp = zmp
        zmp_des = self.dcm_controller.step(dcm, ref.dcm[k], ref.dcm_dot[k])  # Eq. (6.1.7)
        com_dot_cmd = self.zmp_com.step(com[:2], zmp, ref.com[k], ref.com_dot[k], zmp_des)  # Eq. (6.1.9)
        com_cmd = self.zmp_com.com_cmd
        targets = self.foot_targets(k)
        if self.hold_contacts:  # a foot in contact holds where it is (no pull towards the planned footstep)
            for i, foot in enumerate(("left", "right")):
                if self.feet[foot].in_contact[k]:
                    targets[i] = FootTarget(kin.frame_pose(SOLE_FRAMES[foot]))
        z, z_dot = self.com_height(k)
        nu_star = self.qp.solve(targets, np.r_[com_cmd, z], np.r_[com_dot_cmd, z_dot], s_ref, s_dot_ref,
                                torso=self.torso_share(k, crouch))
        o = self.offset
        log = StepLog(com=com - np.r_[o, 0.0], com_desired=np.r_[com_cmd - o, z], dcm=dcm - o,
                      dcm_desired=ref.dcm[k] - o, zmp=raw - o, zmp_desired=zmp_des - o,
                      head=kin.frame_pose(HEAD_FRAME)[:3, 3] - np.r_[o, 0.0])
        return nu_star[6:], log
