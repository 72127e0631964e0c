"""Gait timing, footsteps and foot trajectories of the synthetic walker (step 2 of :mod:`adherent_lite.mocap.synth`).

Taught in ``book/07_mocap_and_retargeting.ipynb``. :func:`step_timing` turns a commanded velocity
into a step period and a double-support share (human walk ratio); :class:`Gait` schedules the
footsteps along the commanded path and fills, frame by frame, each foot's pose, contact state and
share of the body weight: each swing foot lands where the body reference will be half a step after
touchdown, offset sideways by half the step width; stance feet are flat and still; in the double
support before lift-off the heel rises, the foot pivoting about its ball; swing feet follow
minimum-jerk paths with a clearance bump and a toes-down/toes-up pitch profile.

Numbers are from human gait measurements where a source is cited, otherwise chosen by eye and
checked by measurement on generated clips (``tests/test_mocap_synth.py`` asserts the human ranges).
"""

from __future__ import annotations

import functools

import numpy as np

from adherent_lite.mocap.skeleton import SyntheticSkeleton
from adherent_lite.mocap.synth.commands import Commands
from adherent_lite.rigid import axis_rotation

TOE_OUT = np.radians(5.0)
"""Toe-out of each foot from the walking direction, rad: adults walk with the feet turned out by about
5–7° (foot progression angle; Perry & Burnfield, "Gait Analysis", 2nd ed. 2010)."""
STEP_WIDTH = 0.14
"""Lateral distance between the ankle centres when walking straight, m at scale 1: within the
~0.08–0.15 m step widths of adults (Perry & Burnfield 2010); measured 0.139 m on a forward clip."""

WALK_RATIO = 0.0065
"""Forward walk ratio, step length / cadence, m per (step/min): the nearly speed-independent value of
healthy adults, 0.0063–0.0066 (Sekiya & Nagasaki 1998, "Reproducibility of the walking patterns of
normal young adults: test-retest reliability of the walk ratio"). At 1.3 m/s it gives 0.71 m steps at 110 steps/min."""
WALK_RATIO_BACKWARD = 0.0045
"""Walk ratio when walking backwards: chosen shorter than forwards, as people take shorter steps
backwards (Laufer 2005); measured mean step length 0.30 m on a 9 min backward clip, seed 0
(forward, 8.2 min: 0.53 m)."""
WALK_RATIO_SIDE = 0.004
"""Walk ratio of side stepping (lateral speed larger than forward speed): chosen shorter still, so
that side steps stay short and quick."""
MOVING_SPEED = 0.05
"""Planar speed below which the subject steps in place (turning on the spot), m/s; a forward speed
below −MOVING_SPEED counts as walking backwards."""
STEP_PERIOD = (0.5, 0.8)
"""Range of the step period, s: cadence between 75 and 120 steps/min, the range of human walking
from slow to brisk (Perry & Burnfield 2010: about 100–120 steps/min at comfortable speed)."""
IN_PLACE_PERIOD = 0.7
"""Step period when stepping in place or turning on the spot, s (86 steps/min): chosen, a relaxed pace."""
CROUCH_SHORTER_STEPS = 0.2
"""Relative shortening of the walk ratio at full crouch: with bent knees people take shorter steps
(and, with :data:`~adherent_lite.mocap.synth.commands.CROUCH_SLOWER`, walk slower at a similar
cadence). Chosen; the measured steps are at :data:`~adherent_lite.mocap.synth.commands.CROUCH_SLOWER`
(``tests/test_mocap_synth.py`` checks that crouched steps are shorter and slower)."""
DOUBLE_SUPPORT = 0.2
"""Double-support share of each step at and above :data:`NORMAL_SPEED`: about 10 % of the gait cycle
at each of its two double supports, i.e. 20 % of each step, at normal speed (Perry & Burnfield 2010)."""
DOUBLE_SUPPORT_SLOW = 0.15
"""Extra double-support share at standstill, fading linearly to 0 at :data:`NORMAL_SPEED`: double
support grows as walking slows (Perry & Burnfield 2010); measured 0.26 on a forward clip, 0.33 side stepping."""
NORMAL_SPEED = 1.2
"""Walking speed at which the double support has shrunk to its minimum, m/s (normal adult walking)."""

WEIGHT_SETTLE = 0.3
"""Time for the body weight to settle evenly on both feet after a stop, s (chosen)."""
FIRST_WEIGHT_SHIFT = 0.3
"""Double support before the first step from standing, s: gait initiation starts with a weight
shift onto the stance leg lasting a few tenths of a second (chosen at 0.3 s)."""
LANDING_LOOKAHEAD = 0.5
"""A swing foot lands where the body reference will be this many step periods after touchdown, so
consecutive footprints are v·T apart, centred on the path."""
STOP_DISTANCE, STOP_TURN = 0.04, 0.08
"""A step is skipped (the subject stops) when nothing is commanded and the swing foot is within
0.04 m (scale 1) and 0.08 rad of where standing would put it: closer than that is not worth a step."""
LATERAL_REACH = (0.10, 0.75)
"""Range of the swing foot's landing across the stance foot, m at scale 1: at least 0.10 m (feet
never cross) and at most 0.75 m (a wide side step)."""
FORE_AFT_REACH = (-0.6, 0.85)
"""Range of the landing along the stance foot, m at scale 1: a long backward step to a long stride."""
MAX_TURN = 0.6
"""Largest change of foot yaw in one step, rad (34°): chosen, a sharp but comfortable turn."""

HEEL_RISE = np.radians(35.0)
"""Heel-rise angle reached at lift-off for steps of :data:`HEEL_RISE_STEP` and longer, rad: chosen, a
visible push-off that grows with the step (short steps lift the heel less)."""
HEEL_RISE_STEP = 0.9
"""Step length at which the heel rise is full, m at scale 1."""
REFERENCE_STEP = 0.7
"""A brisk step, m: the step length at which the swing clearance and toes-up pitch reach their nominal values."""
CLEARANCE = (0.05, 0.05)
"""Ankle lift at the top of the swing, m at scale 1: 0.05 m plus 0.05 m per :data:`REFERENCE_STEP` of
step (the step factor capped at 1.2), so the toes clear the floor after the heel-rise start and
before the toes-up landing (the tests check that no foot point goes through the floor)."""
LIFT_SKEW = 0.8
"""Exponent of the swing phase in the lift profile sin²(π τ^0.8): the ankle peaks at 42 % of the
swing rather than at half, as a human foot rises early and lowers slowly (chosen by eye)."""
SWING_PITCH = 0.3
"""Toes-up pitch of the foot late in swing for a :data:`REFERENCE_STEP` step, rad (17°), ready for
heel strike; short steps keep at least a fifth of it (chosen by eye)."""
TOE_RELAX = 0.4
"""Fraction of the swing over which the toe joint returns from the push-off bend to neutral."""


# Elementary rotations, batched over angle arrays.
_ry, _rz = (functools.partial(axis_rotation, axis) for axis in "yz")


def minjerk(tau: np.ndarray) -> np.ndarray:
    """Minimum-jerk blend 10τ³ − 15τ⁴ + 6τ⁵ of τ clipped to [0, 1] (zero velocity and acceleration at both ends)."""
    tau = np.clip(tau, 0.0, 1.0)
    return tau**3 * (10 - 15 * tau + 6 * tau**2)


def step_timing(v: np.ndarray, crouch: float) -> tuple[float, float]:
    """Step period T [s] and double-support fraction β from the body-frame velocity ``v`` and crouch level."""
    speed = float(np.hypot(*v))
    walk_ratio = WALK_RATIO if v[0] >= -MOVING_SPEED else WALK_RATIO_BACKWARD
    if abs(v[1]) > abs(v[0]):
        walk_ratio = WALK_RATIO_SIDE
    walk_ratio *= 1.0 - CROUCH_SHORTER_STEPS * crouch
    if speed > MOVING_SPEED:
        length = np.sqrt(walk_ratio * 60.0 * speed)  # L = walk_ratio · cadence and cadence = 60 v / L
        T = float(np.clip(length / speed, *STEP_PERIOD))
    else:
        T = IN_PLACE_PERIOD
    beta = DOUBLE_SUPPORT + DOUBLE_SUPPORT_SLOW * float(np.clip(1.0 - speed / NORMAL_SPEED, 0.0, 1.0))
    return T, beta


class Gait:
    """Footstep schedule and per-frame foot trajectories of one clip (see the module docstring).

    After :meth:`run`, arrays indexed [side, frame] (side 0 = left, 1 = right) hold each foot's
    ankle position (``ankle_xy``, ``ankle_z``), ``yaw``, ``pitch``, toe bend ``toe_rel``,
    ``contact`` and ``flat`` flags, share of the body weight ``weight`` and a swing bump
    ``swing_bump`` (sin of the swing phase); ``standing`` flags the frames of standing still,
    ``footsteps`` lists the touchdowns, ``theta``/``body`` are the commanded heading and path.
    """

    def __init__(self, commands: Commands, sk: SyntheticSkeleton, rng: np.random.Generator, fps: int):
        self.c, self.sk, self.rng, self.fps = commands, sk, rng, fps
        n = commands.t.size
        self.n = n
        dt = 1.0 / fps
        theta = np.concatenate([[0.0], np.cumsum(commands.yaw_rate[:-1] * dt)])
        world_v = np.einsum("nab,nb->na", _rz(theta)[:, :2, :2], commands.velocity)
        self.theta = theta
        self.body = np.concatenate([[[0.0, 0.0]], np.cumsum(world_v[:-1] * dt, axis=0)])
        self.k = sk.scale
        ball = sk.offsets[sk.index("LeftToe")]
        self.ball = ball  # ankle -> ball joint, foot frame
        self.ankle_xy = np.zeros((2, n, 2))
        self.ankle_z = np.full((2, n), sk.ankle_height)
        self.yaw = np.zeros((2, n))
        self.pitch = np.zeros((2, n))
        self.toe_rel = np.zeros((2, n))
        self.contact = np.ones((2, n), bool)
        self.flat = np.ones((2, n), bool)
        self.weight = np.full((2, n), 0.5)  # share of support of each foot
        self.swing_bump = np.zeros((2, n))
        self.standing = np.zeros(n, bool)
        self.footsteps: list[dict] = []

    # --- helpers ---------------------------------------------------------------------------------
    def frames(self, t0: float, t1: float) -> np.ndarray:
        return np.arange(int(np.ceil(t0 * self.fps - 1e-9)), min(self.n, int(np.ceil(t1 * self.fps - 1e-9))))

    def at(self, t: float) -> int:
        return int(np.clip(round(t * self.fps), 0, self.n - 1))

    def standing_target(self, side: int, k: int, width: float) -> np.ndarray:
        sign = 1.0 if side == 0 else -1.0
        th = self.theta[k]
        xy = self.body[k] + _rz(th)[:2, :2] @ np.array([0.0, sign * width / 2])
        return np.array([xy[0], xy[1], th + sign * TOE_OUT])

    def need_walk(self, k: int) -> bool:
        return bool(np.linalg.norm(self.c.velocity[k]) > 1e-3 or abs(self.c.yaw_rate[k]) > 1e-3)

    def set_pose(self, side: int, frames: np.ndarray, pose: np.ndarray) -> None:
        self.ankle_xy[side, frames] = pose[:2]
        self.yaw[side, frames] = pose[2]
        self.ankle_z[side, frames] = self.sk.ankle_height
        self.pitch[side, frames] = 0.0
        self.toe_rel[side, frames] = 0.0
        self.contact[side, frames] = True
        self.flat[side, frames] = True

    # --- the schedule ----------------------------------------------------------------------------
    def run(self) -> None:
        """Walk the whole clip: schedule every step and fill the per-frame arrays."""
        fps, n = self.fps, self.n
        w0 = STEP_WIDTH * self.k
        feet = [self.standing_target(0, 0, w0), self.standing_target(1, 0, w0)]
        t, T_end = 0.0, (n - 1) / fps
        standing, swing = True, 0
        weight_from = 0.5  # support share of the next stance foot at the start of a double support
        while t < T_end:
            k = self.at(t)
            restart = False
            if standing:
                ks = next((j for j in range(k, n) if self.need_walk(j)), None)
                t_go = T_end + 1.0 / fps if ks is None else ks / fps
                fr = self.frames(t, t_go)
                for side in (0, 1):
                    self.set_pose(side, fr, feet[side])
                settle = np.clip((fr / fps - t) / WEIGHT_SETTLE, 0.0, 1.0)
                self.weight[0, fr] = weight_from + (0.5 - weight_from) * settle
                self.weight[1, fr] = 1.0 - self.weight[0, fr]
                self.standing[fr] = True
                if ks is None:
                    break
                t, standing, restart = t_go, False, True
                v = self.c.velocity[ks]
                # the first swing leg is the one on the side of travel, else a coin toss
                swing = (0 if v[1] > 0 else 1) if abs(v[1]) > MOVING_SPEED else int(self.rng.integers(2))
                weight_from = float(self.weight[1 - swing, fr[-1]]) if fr.size else 0.5
            k = self.at(t)
            v, crouch = self.c.velocity[k], self.c.crouch[k]
            T, beta = step_timing(v, crouch)
            ds = FIRST_WEIGHT_SHIFT if restart else beta * T
            t_lift, stance = t + ds, 1 - swing
            t_land = t_lift + (1.0 - beta) * T
            width = w0 + abs(v[1]) * T
            target = self.standing_target(swing, self.at(t_land + LANDING_LOOKAHEAD * T), width)
            target = self._clamp(target, feet[stance], swing, width)
            # stop: nothing commanded and the swing foot already where standing would put it
            rest = self._clamp(self.standing_target(swing, k, w0), feet[stance], swing, w0)
            if (not self.need_walk(k)) and np.linalg.norm(feet[swing][:2] - rest[:2]) < STOP_DISTANCE * self.k \
                    and abs(feet[swing][2] - rest[2]) < STOP_TURN:
                standing, weight_from = True, float(self.weight[0, max(k - 1, 0)])
                continue
            self._double_support(t, t_lift, swing, feet, weight_from, target)
            self._swing(t_lift, t_land, swing, feet, target)
            feet[swing] = target
            self.footsteps.append({"side": "left" if swing == 0 else "right", "t": t_land,
                                   "x": float(target[0]), "y": float(target[1]), "yaw": float(target[2])})
            t, swing, weight_from = t_land, stance, 0.0

    def _clamp(self, target: np.ndarray, stance: np.ndarray, swing: int, width: float) -> np.ndarray:
        """Keep the landing pose humanly reachable from the stance foot (no crossing, bounded)."""
        sign = 1.0 if swing == 0 else -1.0
        R = _rz(stance[2])[:2, :2]
        rel = R.T @ (target[:2] - stance[:2])
        rel[1] = sign * np.clip(sign * rel[1], LATERAL_REACH[0] * self.k, LATERAL_REACH[1] * self.k)
        rel[0] = np.clip(rel[0], FORE_AFT_REACH[0] * self.k, FORE_AFT_REACH[1] * self.k)
        dyaw = np.clip(np.angle(np.exp(1j * (target[2] - stance[2]))), -MAX_TURN, MAX_TURN)
        return np.array([*(stance[:2] + R @ rel), stance[2] + dyaw])

    def _double_support(self, t0, t1, swing, feet, weight_from, target) -> None:
        """Both feet down; weight moves to the stance foot; the swing foot's heel rises (toe pivot)."""
        stance = 1 - swing
        fr = self.frames(t0, t1)
        tau = np.clip((fr / self.fps - t0) / max(t1 - t0, 1e-9), 0.0, 1.0)
        self.set_pose(stance, fr, feet[stance])
        self.set_pose(swing, fr, feet[swing])
        share = weight_from + (1.0 - weight_from) * (3 * tau**2 - 2 * tau**3)
        self.weight[stance, fr], self.weight[swing, fr] = share, 1.0 - share
        step = np.linalg.norm(target[:2] - feet[swing][:2])
        alpha = HEEL_RISE * np.clip(step / (HEEL_RISE_STEP * self.k), 0.0, 1.0)
        phi = alpha * (3 * tau**2 - 2 * tau**3)
        pose = feet[swing]
        Rz = _rz(pose[2])
        ball_world = np.array([pose[0], pose[1], self.sk.ankle_height]) + Rz @ self.ball
        ankle = ball_world - np.einsum("nab,b->na", Rz @ _ry(phi), self.ball)
        self.ankle_xy[swing, fr], self.ankle_z[swing, fr] = ankle[:, :2], ankle[:, 2]
        self.pitch[swing, fr], self.toe_rel[swing, fr] = phi, -phi
        self.flat[swing, fr] = phi < 1e-9
        self.end_pitch = float(phi[-1]) if fr.size else 0.0
        self.end_ankle = ankle[-1] if fr.size else np.array([pose[0], pose[1], self.sk.ankle_height])

    def _swing(self, t0, t1, swing, feet, target) -> None:
        """The swing foot flies to ``target`` (minimum jerk, clearance bump); the stance foot carries all the weight."""
        stance = 1 - swing
        fr = self.frames(t0, t1)
        self.set_pose(stance, fr, feet[stance])
        self.weight[stance, fr], self.weight[swing, fr] = 1.0, 0.0
        tau = np.clip((fr / self.fps - t0) / (t1 - t0), 0.0, 1.0)
        s = minjerk(tau)
        start = self.end_ankle
        alpha = self.end_pitch
        yaw0 = feet[swing][2]
        yaw1 = yaw0 + np.angle(np.exp(1j * (target[2] - yaw0)))
        step = np.linalg.norm(target[:2] - start[:2])
        clearance = self.k * (CLEARANCE[0] + CLEARANCE[1] * np.clip(step / REFERENCE_STEP, 0.0, 1.2))
        lift = np.sin(np.pi * tau**LIFT_SKEW) ** 2
        self.ankle_xy[swing, fr] = start[:2] + s[:, None] * (target[:2] - start[:2])
        self.ankle_z[swing, fr] = start[2] + s * (self.sk.ankle_height - start[2]) + clearance * lift
        self.yaw[swing, fr] = yaw0 + s * (yaw1 - yaw0)
        self.pitch[swing, fr] = (alpha * (1 - tau) ** 3
                                 - SWING_PITCH * np.clip(step / REFERENCE_STEP, 0.2, 1.0) * np.sin(np.pi * tau) ** 2 * tau)
        self.toe_rel[swing, fr] = -alpha * (1 - minjerk(tau / TOE_RELAX))
        self.contact[swing, fr] = False
        self.flat[swing, fr] = False
        self.swing_bump[swing, fr] = np.sin(np.pi * tau)


def gait_stats(gait: Gait, contact: np.ndarray, fps: int) -> dict:
    """Mean step length and width, cadence and double-support share of the walking frames of ``gait``."""
    steps = gait.footsteps
    walking = ~gait.standing
    if len(steps) < 3 or walking.sum() < fps:
        return {"step_length_m": float("nan"), "step_width_m": float("nan"), "cadence_spm": float("nan"),
                "double_support": float("nan")}
    pos = np.array([[s["x"], s["y"]] for s in steps])
    yaw = np.array([s["yaw"] + (TOE_OUT if s["side"] == "right" else -TOE_OUT) for s in steps])
    times = np.array([s["t"] for s in steps])
    dt = np.diff(times)
    ok = dt < 1.0  # consecutive steps of one bout (not across a stop)
    d = np.diff(pos, axis=0)
    c, s_ = np.cos(yaw[:-1]), np.sin(yaw[:-1])
    along, across = c * d[:, 0] + s_ * d[:, 1], -s_ * d[:, 0] + c * d[:, 1]
    both = contact[:, 0] & contact[:, 1]
    if not ok.any():
        return {"step_length_m": float("nan"), "step_width_m": float("nan"), "cadence_spm": float("nan"),
                "double_support": float("nan")}
    return {"step_length_m": float(np.mean(np.abs(along[ok]))), "step_width_m": float(np.mean(np.abs(across[ok]))),
            "cadence_spm": float(60.0 / np.mean(dt[ok])), "double_support": float(np.mean(both[walking]))}
