"""ADHERENT end to end on the simulated iCub (thesis §6.2, Fig. 6.1): :func:`simulate_walking`.

Taught in ``book/09_adherent_walking.ipynb``.

Source (:func:`walking_source`: the shipped MANN for a joystick script by default, the nominal
joystick plan on request, or a retargeted trajectory) → footstep and postural extractors →
trajectory scaling (§6.4.3) →
:class:`~adherent_lite.walking.controller.WalkingController` at 100 Hz → joint position references
for :class:`~adherent_lite.sim.ICubSim` (physics at 1 kHz).

**Success** (:func:`walking_success`, the one definition used everywhere): no link but the feet
touched the ground, the base stayed above 60 % of its standing height, and the base covered at least
70 % of the scaled planned displacement (the projection of its planar displacement on the plan's,
start to end of the feet midpoint; a plan that does not move only needs the first two).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from adherent_lite.checks import as_choice, as_positive, as_real, as_rng
from adherent_lite.control.footsteps import Footstep, contact_schedule
from adherent_lite.control.wholebody_qp import QPInfeasibleError
from adherent_lite.walking.controller import SOLE_FRAMES, Gains, WalkingController
from adherent_lite.walking.extract import PosturalExtractor, extract_footsteps, scale_factor, scale_footsteps
from adherent_lite.walking.joystick import JoystickScript, mann_trajectory, nominal_footsteps

CONTROL_DT = 0.01
PHYSICS_PER_CONTROL = 10
SETTLE = 1.0
MIN_HEIGHT_RATIO, MIN_COVERED = 0.6, 0.7
CROUCH_SMOOTHING = 1.0
"""Window [s] of the moving average of the source's CoM height change that a crouching source adds
to the CoM height reference (:func:`simulate_walking`)."""
CROUCH_HEIGHT_SHARE = 0.5
"""Share of that change the CoM height reference follows (``crouch_height``; the thesis: 0, a
constant height). Measured with the chapter-10 model, crouched forward walking (button at 3 s, 26 s):
following all of it (its crouch lowers the head 19.5 cm, deeper than the data's 16.8 cm) the QP
became infeasible at 4.6 s, in the descent; half of it walked 13 crouched steps with the controlled
head 21 cm lower than upright; none of it walked too, but the head only 4.6 cm lower (leaning).
(Measured with the 3 cm walking height of :class:`~adherent_lite.walking.controller.Gains` then;
with today's 2 cm and the gradual torso return: half, 20 cm; none, 3.2 cm.)"""

__all__ = ["WalkingResult", "WalkingSource", "simulate_walking", "walking_source", "walking_success",
           "FOOTSTEP_SOURCES"]


def walking_success(fell: bool, min_base_height: float, standing_height: float, covered: float) -> bool:
    """The success criterion of the module docstring (``covered`` the fraction of the planned displacement)."""
    return (not fell) and min_base_height > MIN_HEIGHT_RATIO * standing_height and covered >= MIN_COVERED


@dataclass
class WalkingResult:
    """One simulated walk; arrays over the N control instants ``t`` (fields of the issue's API).

    ``base_positions`` (N, 3) and ``base_poses`` (N, 4, 4) are the measured world position and pose
    ᴵH_B of ``root_link``; ``footsteps`` the plan in the world frame.
    :func:`~adherent_lite.walking.animation.walking_animation` replays a result in meshcat.
    ``head_positions`` (N, 3) is the measured world position of the head frame, ``crouch`` (N,) the
    source's crouch button at each instant (the torso task is off where it is True)."""

    fell: bool
    t: np.ndarray
    com: np.ndarray
    com_desired: np.ndarray
    dcm: np.ndarray
    dcm_desired: np.ndarray
    zmp: np.ndarray
    zmp_desired: np.ndarray
    base_positions: np.ndarray
    base_poses: np.ndarray
    footsteps: list
    joint_positions: np.ndarray
    postural: np.ndarray
    control_step_time: np.ndarray
    source: str
    covered: float
    standing_height: float
    failure: str = ""
    planned_com: np.ndarray = field(default=None, repr=False)
    head_positions: np.ndarray = field(default=None, repr=False)
    crouch: np.ndarray = field(default=None, repr=False)

    @property
    def n_steps(self) -> int:
        """Number of footsteps (after the two initial contacts) that touched down within ``t``."""
        return sum(1 for s in self.footsteps if 0 < s.t_on <= self.t[-1])

    @property
    def success(self) -> bool:
        return walking_success(self.fell, float(self.base_positions[:, 2].min()), self.standing_height, self.covered)

    def summary(self) -> str:
        """One line: source, steps, success (or the failure) and the largest DCM and CoM errors."""
        outcome = "success" if self.success else f"failure ({self.failure or f'covered {self.covered:.0%}'})"
        return (f"{self.source}: {self.n_steps} steps, {outcome}, max DCM error {self.error('dcm').max() * 100:.1f} cm, "
                f"max CoM error {self.error('com').max() * 100:.1f} cm")

    def error(self, name: str) -> np.ndarray:
        """(N,) planar norm of measured − desired for ``name`` in ("com", "dcm", "zmp")."""
        name = as_choice(name, "name", ("com", "dcm", "zmp"))
        a, b = getattr(self, name), getattr(self, f"{name}_desired")
        return np.linalg.norm(a[:, :2] - b[:, :2], axis=1)


def _align(steps, H_from, H_to) -> list[Footstep]:
    """Footsteps moved by the planar transform taking the frame H_from to H_to (x, y, yaw)."""
    yaw_a, yaw_b = np.arctan2(H_from[1, 0], H_from[0, 0]), np.arctan2(H_to[1, 0], H_to[0, 0])
    d = yaw_b - yaw_a
    R = np.array([[np.cos(d), -np.sin(d)], [np.sin(d), np.cos(d)]])
    return [Footstep(s.foot, tuple(H_to[:2, 3] + R @ (s.xy - H_from[:2, 3])), s.yaw + d, s.t_on, s.t_off) for s in steps]


def _mid_frame(poses_l, poses_r) -> np.ndarray:
    H = np.eye(4)
    H[:2, 3] = 0.5 * (poses_l[:2, 3] + poses_r[:2, 3])
    yaw = np.arctan2(poses_l[1, 0] + poses_r[1, 0], poses_l[0, 0] + poses_r[0, 0])
    H[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
    return H


FOOTSTEP_SOURCES = ("auto", "mann", "nominal")
"""Where a joystick script's footsteps come from: the MANN generator (``"mann"``), the nominal plan of
:func:`~adherent_lite.walking.joystick.nominal_footsteps` (``"nominal"``), or MANN when trained weights
are shipped (they are, in ``data/mann/``) and the nominal plan otherwise (``"auto"``, the default)."""


class WalkingSource(NamedTuple):
    """The controller's inputs from one source: unscaled ``steps`` in the source's frame, that
    frame's mid-feet pose ``frame`` (4, 4) at the start, the ``postural`` extractor (None for the
    nominal plan, which has no joints), the source's ``name``; for a crouching MANN source also
    ``crouch``, the button (M,), and ``height``, the 1 s moving average of the source's CoM height
    change (M,) [m], both over the extractor's times (None otherwise)."""

    steps: list
    frame: np.ndarray
    postural: PosturalExtractor | None
    name: str
    crouch: np.ndarray | None = None
    height: np.ndarray | None = None


def walking_source(script_or_trajectory, duration, robot, time_scale=1.0, footsteps="auto",
                   warn_fixed=True) -> WalkingSource:
    """Footsteps and postural of a joystick script (``footsteps`` one of :data:`FOOTSTEP_SOURCES`) or of a
    :class:`~adherent_lite.retarget.RetargetedTrajectory`, over ``duration`` seconds of nominal time
    (``time_scale`` c_v: the script's times are those of the scaled walk). ``warn_fixed``: warn when
    ``"auto"`` falls back to the nominal plan (no shipped MANN), whose postural is fixed."""
    from adherent_lite.kinematics import Kinematics
    from adherent_lite.retarget.trajectory import RetargetedTrajectory

    footsteps = as_choice(footsteps, "footsteps", FOOTSTEP_SOURCES)
    traj = script_or_trajectory
    nominal = "nominal joystick plan"
    if isinstance(traj, JoystickScript):
        if footsteps == "nominal":
            if traj.crouches:
                raise ValueError("a script that presses the crouch button needs the MANN source (footsteps='mann' "
                                 "or 'auto'): the nominal plan has no postural to crouch with")
            return WalkingSource(nominal_footsteps(traj, duration, time_scale=time_scale), np.eye(4), None, nominal)
        try:
            traj = mann_trajectory(traj, duration, robot=robot, time_scale=time_scale)
        except FileNotFoundError:
            if footsteps == "mann" or traj.crouches:
                raise
            if warn_fixed:
                warnings.warn("no trained MANN shipped in data/mann/: footsteps come from the nominal joystick "
                              "plan (adherent_lite.walking.joystick.nominal_footsteps) and the postural is fixed",
                              stacklevel=3)
            return WalkingSource(nominal_footsteps(script_or_trajectory, duration, time_scale=time_scale), np.eye(4),
                                 None, nominal)
        name = "MANN"
    elif isinstance(traj, RetargetedTrajectory):
        name = f"trajectory ({traj.source or 'retargeted'})"
    else:
        raise TypeError("script_or_trajectory must be a JoystickScript or a RetargetedTrajectory; "
                        f"got {type(traj).__name__}")
    kin = Kinematics.from_robot(robot)
    soles = {f: [] for f in SOLE_FRAMES}
    com_z = []
    for H, s in zip(traj.base_poses, traj.joint_positions):
        kin.update(H, s)
        com_z.append(kin.com()[2])
        for f, frame in SOLE_FRAMES.items():
            soles[f].append(kin.frame_pose(frame))
    soles = {f: np.array(v) for f, v in soles.items()}
    steps = extract_footsteps(traj.t, traj.support_foot, soles)
    t_post = traj.t - traj.t[0] + 1.0  # extract_footsteps' initial double support
    crouch = traj.metadata.get("crouch") if isinstance(traj.metadata, dict) else None
    height = None
    if crouch is not None and np.any(crouch):
        crouch = np.asarray(crouch, bool)
        height = _smoothed(np.asarray(com_z) - com_z[0], int(round(CROUCH_SMOOTHING / np.median(np.diff(traj.t)))))
    else:
        crouch = None
    return WalkingSource(steps, _mid_frame(soles["left"][0], soles["right"][0]),
                         PosturalExtractor(t_post, traj.joint_positions), name, crouch, height)


def _smoothed(x: np.ndarray, window: int) -> np.ndarray:
    """Centred moving average over ``window`` samples (the window shrinks at the edges)."""
    kernel = np.ones(max(window, 1))
    return np.convolve(x, kernel, "same") / np.convolve(np.ones_like(x), kernel, "same")


def simulate_walking(script_or_trajectory, duration=12.0, speed_scale=0.5, step_scale=0.6, postural="mann", seed=0, *,
                     solver="daqp", gains: Gains = Gains(), sim=None, footsteps: str = "auto",
                     crouch_height: float = CROUCH_HEIGHT_SHARE) -> WalkingResult:
    """Walk the simulated iCub along a joystick script or a trajectory for ``duration`` seconds.

    The defaults are ADHERENT as the book runs it: a joystick script goes through the shipped MANN
    (chapter 8), whose support-foot changes give the footsteps and whose torso and arm joints give
    the postural; a script that presses the crouch button (4th field) goes through the crouching
    MANN (chapter 10): the torso task is off while it is pressed and the CoM height reference
    follows ``crouch_height`` (:data:`CROUCH_HEIGHT_SHARE`) of the generated CoM height change (its
    :data:`CROUCH_SMOOTHING` moving average; ours: with a constant CoM height the robot could only
    lean, not lower itself). ``speed_scale`` c_v and ``step_scale`` c_f in (0, 1] (§6.4.3); ``postural`` "mann" (the source's
    torso and arm joints, interpolated, blended in from the standing posture during the initial
    double support; the legs keep the standing posture: measured on a retargeted synthetic forward
    walk, the source's straighter human knees and hip rolls as leg postural tipped the robot over
    sideways at the first step, 5.9 s, against 16.1 s with the standing legs) or "fixed" (the
    initial standing posture); ``seed`` reserved for
    randomized runs (the nominal simulation is deterministic); ``sim`` an :class:`ICubSim` to reuse;
    ``footsteps`` (joystick scripts only): one of :data:`FOOTSTEP_SOURCES`. With ``"nominal"`` the
    postural is the fixed standing posture whatever ``postural`` says (the plan has no joints).
    """
    from adherent_lite.sim.posture import postural_configuration
    from adherent_lite.kinematics import Kinematics
    from adherent_lite.sim import ICubSim

    duration = as_positive(duration, "duration")
    crouch_height = as_real(crouch_height, "crouch_height", low=0.0, high=1.0)
    c_v, c_f = scale_factor(speed_scale, "speed_scale"), scale_factor(step_scale, "step_scale")
    postural = as_choice(postural, "postural", ("mann", "fixed"))
    footsteps = as_choice(footsteps, "footsteps", FOOTSTEP_SOURCES)
    as_rng(seed)
    sim = sim or ICubSim()
    robot = sim.robot
    steps, H_src, extractor, name, crouch, height = walking_source(script_or_trajectory, duration * c_v, robot, c_v,
                                                                   footsteps, warn_fixed=postural == "mann")
    steps = scale_footsteps(steps, c_v, c_f)
    contact_schedule(steps)  # a clear error for an empty or broken plan

    s0 = postural_configuration(robot)
    sim.reset(joint_positions=s0)
    sim.step(int(SETTLE / 1e-3))
    kin = Kinematics.from_robot(robot)
    H, s, nu = sim.state()
    kin.update(H, s, nu)
    Hl, Hr = kin.frame_pose("l_sole"), kin.frame_pose("r_sole")
    steps = _align(steps, H_src, _mid_frame(Hl, Hr))
    com0, ground = kin.com(), 0.5 * (Hl[2, 3] + Hr[2, 3])
    t = np.arange(0.0, duration, CONTROL_DT)
    ctrl = WalkingController(kin, steps, t, CONTROL_DT, com0[2] - ground, com0, robot.joint_indices("controlled"),
                             robot.lower_limits, robot.upper_limits, ground_z=ground, gains=gains, solver=solver,
                             height_offset=None if height is None else crouch_height * np.interp(t * c_v, extractor.t,
                                                                                                  height))
    use_source = postural == "mann" and extractor is not None
    upper = np.ones(robot.n_joints)
    upper[robot.joint_indices("legs")] = 0.0
    s_des, log, failure = s.copy(), [], ""
    standing = H[2, 3]
    for k, tk in enumerate(t):
        H, s, nu = sim.state()
        start = time.perf_counter()
        if use_source:
            s_ref, s_dot_ref = extractor.at(tk * c_v)
            blend = min(tk * c_v / extractor.t[0], 1.0) * upper  # from the standing posture to the source's
            s_ref = s0 + blend * (s_ref - s0)
            s_dot_ref = blend * s_dot_ref * c_v
        else:
            s_ref, s_dot_ref = s0, np.zeros_like(s0)
        crouching = crouch is not None and bool(crouch[max(np.searchsorted(extractor.t, tk * c_v, "right") - 1, 0)])
        try:
            s_dot, entry = ctrl.step(k, H, s, nu, sim.zmp(), s_ref, s_dot_ref, crouch=crouching)
        except QPInfeasibleError as err:
            failure = f"QP infeasible at t = {tk:.2f} s: {err}"
            break
        s_des = s_des + CONTROL_DT * s_dot
        elapsed = time.perf_counter() - start
        sim.set_joint_references(s_des, s_dot)
        sim.step(PHYSICS_PER_CONTROL)
        log.append((entry, H.copy(), s.copy(), s_ref, elapsed, crouching))
        if sim.links_touching_ground():
            failure = f"{sorted(sim.links_touching_ground())} touched the ground at t = {tk:.2f} s"
            break
        if H[2, 3] < MIN_HEIGHT_RATIO * standing:
            failure = f"base below 60 % of its standing height at t = {tk:.2f} s"
            break
    n = len(log)
    poses = np.array([e[1] for e in log]).reshape(-1, 4, 4)
    base = poses[:, :3, 3]
    planned = steps_midpoint(steps, t[-1]) - steps_midpoint(steps, 0.0)
    moved = base[-1, :2] - base[0, :2]
    covered = 1.0 if np.linalg.norm(planned) < 0.05 else float(moved @ planned / (planned @ planned))
    return WalkingResult(
        fell=bool(failure), t=t[:n], com=np.array([e[0].com for e in log]),
        com_desired=np.array([e[0].com_desired for e in log]), dcm=np.array([e[0].dcm for e in log]),
        dcm_desired=np.array([e[0].dcm_desired for e in log]), zmp=np.array([e[0].zmp for e in log]),
        zmp_desired=np.array([e[0].zmp_desired for e in log]), base_positions=base, base_poses=poses, footsteps=steps,
        joint_positions=np.array([e[2] for e in log]), postural=np.array([e[3] for e in log]),
        control_step_time=np.array([e[4] for e in log]), source=name, covered=covered, standing_height=standing,
        failure=failure, planned_com=ctrl.ref.com[:n], head_positions=np.array([e[0].head for e in log]).reshape(-1, 3),
        crouch=np.array([e[5] for e in log], bool))


def steps_midpoint(steps, t: float) -> np.ndarray:
    """Midpoint (2,) of the two feet's contacts active at ``t`` (``inf``: the final ones)."""
    out = []
    for foot in SOLE_FRAMES:
        mine = sorted((s for s in steps if s.foot == foot), key=lambda s: s.t_on)
        active = [s for s in mine if s.t_on <= t] or mine[:1]
        out.append(active[-1].xy)
    return np.mean(out, axis=0)
