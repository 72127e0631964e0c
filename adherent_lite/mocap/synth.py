"""Synthetic human walking, written as BVH at 60 Hz (the book's stand-in for the thesis dataset).

The thesis trains on about an hour of Xsens motion capture (Table 5.1: forward, backward, side,
diagonal and mixed walking with continuous steering, stops and restarts) plus 25 minutes of
crouched walking with crouch↔upright transitions (Table 6.1). That data cannot ship with the book,
so this module makes motions with the same structure from a seeded procedural gait model. **The
shipped data are synthetic**; :func:`adherent_lite.mocap.read_bvh` reads real CMU clips and
:func:`adherent_lite.mocap.read_adherent_log` the real dataset through the same pipeline.

How a clip is made
------------------
1. A joystick-like command process (:func:`joystick_commands`) draws, segment by segment, a planar
   velocity in the body frame, a yaw rate with a slow wander (continuous steering), stops, and for
   crouched sets a crouch level; commands are low-pass filtered like a thumb on a stick and have a
   small dead zone. Integrating them gives a body reference path c(t), θ(t).
2. Footsteps: each swing foot lands where the body reference will be half a step after touchdown,
   offset sideways by half the step width, so consecutive footprints are v·T apart (step length
   L and period T follow the human walk ratio L ≈ 0.0065 m·min × cadence for forward walking, a
   shorter one backwards; double support takes 20–35 % of each step, more when slow). Stance feet
   are flat and do not move; in the double support before lift-off the heel rises, the foot
   pivoting about the ball, which stays put; swing feet follow minimum-jerk paths with a clearance
   bump and a toes-down/toes-up pitch profile.
3. Pelvis: horizontally, a zero-phase Gaussian smoothing of a ZMP-like reference that sits under
   the stance foot and moves across in double support (this gives the lateral sway toward the
   stance leg); vertically, as high as the legs allow below a nominal height (this gives the
   double-support dip, the "bob"), lowered by the crouch level; yaw follows the feet with a
   rotation toward the swinging leg, roll drops on the swing side.
4. Legs by analytic two-link inverse kinematics (knee in the plane of the foot direction); spine
   interpolating from the pelvis to a counter-rotating, slightly leaning thorax; a steady head
   that looks along the path; arms swinging in counter-phase with the legs, elbows flexing more
   on the forward swing.

The skeleton is :class:`~adherent_lite.mocap.skeleton.SyntheticSkeleton` (Xsens segment names).
Everything is deterministic for a seed.

>>> clip = generate_clip("forward", duration=6.0, seed=1)
>>> clip.motion.frame_rate, clip.motion.n_frames
(60.0, 360)
"""

from __future__ import annotations

import argparse
import functools
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from adherent_lite import rigid
from adherent_lite.mocap.motion import HumanMotion, chain_positions
from adherent_lite.mocap.skeleton import SEGMENT_MAPS, SyntheticSkeleton

FPS = 60
KINDS = ("forward", "backward", "side", "diagonal", "mixed")
TABLE_5_1_MINUTES = {"forward": 8.2, "backward": 9.0, "side": 9.45, "diagonal": 4.2, "mixed": 30.48}
"""Durations of the thesis dataset (Table 5.1), minutes, before mirroring."""
TABLE_6_1_MINUTES = {"forward": 3.8, "backward": 3.5, "side": 3.8, "diagonal": 1.6, "mixed": 11.4}
"""Durations of the crouching dataset (Table 6.1), minutes, before mirroring."""

_DEADZONE_V = 0.08      # m/s
_DEADZONE_W = 0.10      # rad/s
_TOE_OUT = np.radians(5.0)
_STEP_WIDTH = 0.14      # m between ankle centres at scale 1
_SWAY_SIGMA = 0.25      # s, Gaussian smoothing of the ZMP-like reference
_CROUCH_DROP = 0.14     # m pelvis drop at full crouch (scale 1)


# -------------------------------------------------------------------------------------------------
# commands
# -------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Commands:
    """Joystick-like commands sampled at the frame rate.

    ``velocity`` (N, 2): [forward, left] m/s in the body frame; ``yaw_rate`` (N,) rad/s;
    ``crouch`` (N,) in [0, 1]; ``kind`` (N,) the walking pattern of each frame's segment.
    """

    t: np.ndarray
    velocity: np.ndarray
    yaw_rate: np.ndarray
    crouch: np.ndarray
    kind: np.ndarray


def _lowpass(x: np.ndarray, tau: float, dt: float) -> np.ndarray:
    """Two cascaded first-order filters (critically damped), causal, starting at x[0]."""
    a = dt / (tau + dt)
    out = np.array(x, dtype=float)
    for _ in range(2):
        y = out.copy()
        for k in range(1, len(y)):
            y[k] = y[k - 1] + a * (out[k] - y[k - 1])
        out = y
    return out


def _deadzone(v: np.ndarray, width: float) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True) if v.ndim > 1 else np.abs(v)
    gain = np.clip(norm - width, 0.0, None) / np.maximum(norm, 1e-12)
    return v * gain


def _segment_target(kind: str, rng: np.random.Generator) -> tuple[np.ndarray, float]:
    if kind == "forward":
        return np.array([rng.uniform(0.5, 1.5), 0.0]), rng.uniform(-0.35, 0.35)
    if kind == "backward":
        return np.array([-rng.uniform(0.3, 0.8), 0.0]), rng.uniform(-0.25, 0.25)
    if kind == "side":
        return np.array([0.0, rng.choice([-1.0, 1.0]) * rng.uniform(0.2, 0.45)]), rng.uniform(-0.15, 0.15)
    if kind == "diagonal":
        angle = np.radians(rng.choice([45.0, 135.0, -45.0, -135.0]))
        speed = rng.uniform(0.3, 0.8)
        return speed * np.array([np.cos(angle), np.sin(angle)]), rng.uniform(-0.15, 0.15)
    raise ValueError(f"kind must be one of {KINDS}; got {kind!r}")


def joystick_commands(kind: str, duration: float, rng: np.random.Generator, fps: int = FPS,
                      crouch: bool = False, stop_probability: float = 0.35) -> Commands:
    """A random command sequence of the structure of thesis Table 5.1 (or 6.1 with ``crouch``).

    Segments of 2.5–5 s each hold a target velocity of the given ``kind`` (``"mixed"`` draws a
    kind per segment) and a yaw rate plus a slow sinusoidal wander; with ``stop_probability`` a
    segment is a 1.5–3 s stop instead. With ``crouch`` the crouch level toggles between upright
    (0) and crouched (0.6–1) at most segment changes, so transitions happen while stepping. Each
    clip starts and ends with the subject standing still.
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS}; got {kind!r}")
    if not isinstance(rng, np.random.Generator):
        raise TypeError("rng must be a numpy.random.Generator (e.g. np.random.default_rng(0))")
    if not (isinstance(duration, (int, float)) and duration >= 4.0):
        raise ValueError(f"duration must be a number of seconds >= 4; got {duration!r}")
    if not 0.0 <= stop_probability < 1.0:
        raise ValueError(f"stop_probability must be in [0, 1); got {stop_probability}")
    dt = 1.0 / fps
    n = int(round(duration * fps))
    t = np.arange(n) * dt
    vel = np.zeros((n, 2))
    yaw = np.zeros(n)
    crouch_level = np.zeros(n)
    kinds = np.full(n, "stand", dtype=object)
    level = float(rng.uniform(0.6, 1.0)) if crouch and rng.random() < 0.5 else 0.0
    k = int(1.0 * fps)  # stand still for the first second
    crouch_level[:k] = level
    end = n - int(1.5 * fps)  # and for the last 1.5 s
    previous_stop = True
    while k < end:
        stop = (not previous_stop) and rng.random() < stop_probability
        length = int(round((rng.uniform(1.5, 3.0) if stop else rng.uniform(2.5, 5.0)) * fps))
        sl = slice(k, min(k + length, end))
        if crouch and not stop and rng.random() < 0.7:
            level = 0.0 if level > 0 else float(rng.uniform(0.6, 1.0))
        crouch_level[sl] = level
        if not stop:
            this_kind = str(rng.choice(KINDS[:4])) if kind == "mixed" else kind
            v, w = _segment_target(this_kind, rng)
            vel[sl] = v
            wander = rng.uniform(0.05, 0.2) * np.sin(2 * np.pi * t[sl] / rng.uniform(3.0, 8.0) + rng.uniform(0, 2 * np.pi))
            yaw[sl] = w + wander * (1.0 if this_kind in ("forward", "backward") else 0.4)
            kinds[sl] = this_kind
        previous_stop = stop
        k += length
    crouch_level[end:] = level
    vel = _deadzone(np.stack([_lowpass(vel[:, i], 0.35, dt) for i in range(2)], axis=1), _DEADZONE_V)
    yaw = _deadzone(_lowpass(yaw, 0.35, dt), _DEADZONE_W)
    crouch_level = np.clip(_lowpass(crouch_level, 0.45, dt), 0.0, 1.0)
    return Commands(t=t, velocity=vel, yaw_rate=yaw, crouch=crouch_level, kind=kinds.astype(str))


# -------------------------------------------------------------------------------------------------
# gait
# -------------------------------------------------------------------------------------------------


@dataclass
class SynthClip:
    """A synthetic clip: the motion plus the gait facts it was built from (for tests and tables).

    ``contact`` (N, 2) is True where the left/right foot is on the ground (flat, or pivoting on
    its ball during heel rise); ``flat`` (N, 2) where it is flat; ``standing`` (N,) where the
    subject stands still; ``footsteps`` lists each touchdown (side, time, ankle x, y, yaw).
    """

    motion: HumanMotion
    commands: Commands
    contact: np.ndarray
    flat: np.ndarray
    standing: np.ndarray
    footsteps: list[dict]
    kind: str
    crouched: bool
    seed: int | None = None
    stats: dict = field(default_factory=dict)

    @property
    def n_stops(self) -> int:
        """Times the subject comes to a stop after walking (thesis Tables 5.1/6.1 "Stops")."""
        s = self.standing.astype(int)
        return int(np.sum(np.diff(s) == 1))

    @property
    def n_transitions(self) -> int:
        """Crouch↔upright transitions made while stepping (Table 6.1 "Transitions")."""
        c = self.commands.crouch > 0.5
        changes = np.flatnonzero(np.diff(c.astype(int)) != 0) + 1
        return int(np.sum(~self.standing[changes]))

    def summary(self) -> dict:
        """One row of the dataset table: duration, datapoints, stops, transitions and gait stats."""
        return {"motion": self.kind + (" (crouched)" if self.crouched else ""),
                "duration_min": self.motion.duration / 60.0, "datapoints": self.motion.n_frames,
                "stops": self.n_stops, "transitions": self.n_transitions, **self.stats}

    def save(self, path: str | os.PathLike) -> Path:
        """Write ``path`` (.bvh) and its sidecar ``path.with_suffix('.json')`` (gait facts)."""
        from adherent_lite.mocap.bvh import write_bvh

        path = Path(path)
        write_bvh(path, self.motion)
        facts = {"kind": self.kind, "crouched": self.crouched, "seed": self.seed, **self.summary(),
                 "footsteps": self.footsteps}
        path.with_suffix(".json").write_text(json.dumps(facts, indent=1, default=float))
        return path


# Elementary rotations (batched over angle arrays), R_z(yaw) @ R_y(pitch) @ R_x(roll) compose the segments.
_rx, _ry, _rz = (functools.partial(rigid.axis_rotation, axis) for axis in "xyz")


def _minjerk(tau: np.ndarray) -> np.ndarray:
    tau = np.clip(tau, 0.0, 1.0)
    return tau**3 * (10 - 15 * tau + 6 * tau**2)


def _slerp(Ra: np.ndarray, Rb: np.ndarray, f: float) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    rel = Rotation.from_matrix(np.swapaxes(Ra, -1, -2) @ Rb).as_rotvec()
    return Ra @ Rotation.from_rotvec(f * rel).as_matrix()


def _gauss(x: np.ndarray, sigma_s: float, fps: int) -> np.ndarray:
    from scipy.ndimage import gaussian_filter1d

    return gaussian_filter1d(x, sigma_s * fps, axis=0, mode="nearest")


def _step_timing(v: np.ndarray, crouch: float) -> tuple[float, float]:
    """Step period T [s] and double-support fraction β from the body-frame velocity."""
    speed = float(np.hypot(*v))
    walk_ratio = 0.0065 if v[0] >= -0.05 else 0.0045  # m per (step/min): shorter steps backwards
    if abs(v[1]) > abs(v[0]):
        walk_ratio = 0.004  # side stepping
    if speed > 0.05:
        length = np.sqrt(walk_ratio * 60.0 * speed)
        T = float(np.clip(length / speed, 0.5, 0.8))
    else:
        T = 0.7
    T *= 1.0 + 0.15 * crouch
    beta = 0.2 + 0.15 * float(np.clip(1.0 - speed / 1.2, 0.0, 1.0))
    return T, beta


class _Gait:
    """Footstep schedule and per-frame foot trajectories (see the module docstring, step 2)."""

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
        return np.array([xy[0], xy[1], th + sign * _TOE_OUT])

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
        sk, fps, n = self.sk, self.fps, self.n
        w0 = _STEP_WIDTH * self.k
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
                settle = np.clip((fr / fps - t) / 0.3, 0.0, 1.0)
                self.weight[0, fr] = weight_from + (0.5 - weight_from) * settle
                self.weight[1, fr] = 1.0 - self.weight[0, fr]
                self.standing[fr] = True
                if ks is None:
                    break
                t, standing, restart = t_go, False, True
                v = self.c.velocity[ks]
                swing = (0 if v[1] > 0 else 1) if abs(v[1]) > 0.05 else int(self.rng.integers(2))
                weight_from = float(self.weight[1 - swing, fr[-1]]) if fr.size else 0.5
            k = self.at(t)
            v, crouch = self.c.velocity[k], self.c.crouch[k]
            T, beta = _step_timing(v, crouch)
            ds = 0.3 if restart else beta * T  # a first step starts with a longer weight shift
            t_lift, stance = t + ds, 1 - swing
            t_land = t_lift + (1.0 - beta) * T
            width = w0 + abs(v[1]) * T
            target = self.standing_target(swing, self.at(t_land + 0.5 * T), width)
            target = self._clamp(target, feet[stance], swing, width)
            # stop: nothing commanded and the swing foot already where standing would put it
            rest = self._clamp(self.standing_target(swing, k, w0), feet[stance], swing, w0)
            if (not self.need_walk(k)) and np.linalg.norm(feet[swing][:2] - rest[:2]) < 0.04 * self.k \
                    and abs(feet[swing][2] - rest[2]) < 0.08:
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
        rel[1] = sign * np.clip(sign * rel[1], 0.10 * self.k, 0.75 * self.k)
        rel[0] = np.clip(rel[0], -0.6 * self.k, 0.85 * self.k)
        dyaw = np.clip(np.angle(np.exp(1j * (target[2] - stance[2]))), -0.6, 0.6)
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
        alpha = np.radians(35.0) * np.clip(step / (0.9 * self.k), 0.0, 1.0)  # heel rise grows with the step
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
        stance = 1 - swing
        fr = self.frames(t0, t1)
        self.set_pose(stance, fr, feet[stance])
        self.weight[stance, fr], self.weight[swing, fr] = 1.0, 0.0
        tau = np.clip((fr / self.fps - t0) / (t1 - t0), 0.0, 1.0)
        s = _minjerk(tau)
        start = self.end_ankle
        alpha = self.end_pitch
        yaw0 = feet[swing][2]
        yaw1 = yaw0 + np.angle(np.exp(1j * (target[2] - yaw0)))
        step = np.linalg.norm(target[:2] - start[:2])
        clearance = self.k * (0.05 + 0.05 * np.clip(step / 0.7, 0.0, 1.2))
        lift = np.sin(np.pi * tau**0.8) ** 2
        self.ankle_xy[swing, fr] = start[:2] + s[:, None] * (target[:2] - start[:2])
        self.ankle_z[swing, fr] = start[2] + s * (self.sk.ankle_height - start[2]) + clearance * lift
        self.yaw[swing, fr] = yaw0 + s * (yaw1 - yaw0)
        self.pitch[swing, fr] = alpha * (1 - tau) ** 3 - 0.3 * np.clip(step / 0.7, 0.2, 1.0) * np.sin(np.pi * tau) ** 2 * tau
        self.toe_rel[swing, fr] = -alpha * (1 - _minjerk(tau / 0.4))
        self.contact[swing, fr] = False
        self.flat[swing, fr] = False
        self.swing_bump[swing, fr] = np.sin(np.pi * tau)


def _leg_ik(hip: np.ndarray, ankle: np.ndarray, forward: np.ndarray, l1: float, l2: float):
    """Thigh and shank world orientations putting the ankle at ``ankle`` (knee toward ``forward``).

    Returns (R_thigh, R_shank, clipped) with the segment z axes along the bones (pointing up, as in
    the N-pose) and the y axes along the knee axis.
    """
    d_vec = ankle - hip
    d = np.linalg.norm(d_vec, axis=1)
    d_max = (l1 + l2) * (1.0 - 1e-7)
    clipped = d > d_max
    u = d_vec / d[:, None]
    d = np.minimum(d, d_max)
    y = np.cross(forward, u)
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    ahead = np.cross(u, y)
    cos_a = np.clip((l1**2 + d**2 - l2**2) / (2 * l1 * d), -1.0, 1.0)
    sin_a = np.sqrt(1.0 - cos_a**2)
    knee = hip + l1 * (cos_a[:, None] * u + sin_a[:, None] * ahead)
    foot = hip + d[:, None] * u

    def frame(z: np.ndarray) -> np.ndarray:
        z = z / np.linalg.norm(z, axis=1, keepdims=True)
        yy = y - np.sum(y * z, axis=1, keepdims=True) * z
        yy /= np.linalg.norm(yy, axis=1, keepdims=True)
        return np.stack([np.cross(yy, z), yy, z], axis=2)

    return frame(hip - knee), frame(knee - foot), clipped


def synthesize(commands: Commands, rng: np.random.Generator, height: float = 1.75, kind: str = "mixed",
               crouched: bool = False, seed: int | None = None) -> SynthClip:
    """Turn a command sequence into a :class:`SynthClip` (module docstring, steps 2–4)."""
    if not isinstance(rng, np.random.Generator):
        raise TypeError("rng must be a numpy.random.Generator")
    sk = SyntheticSkeleton(height)
    fps = int(round(1.0 / (commands.t[1] - commands.t[0])))
    gait = _Gait(commands, sk, rng, fps)
    gait.run()
    n, k = commands.t.size, sk.scale
    J = len(sk.names)
    idx = sk.index
    R = np.broadcast_to(np.eye(3), (n, J, 3, 3)).copy()

    # feet (0 = left, 1 = right)
    R_foot = [_rz(gait.yaw[s]) @ _ry(gait.pitch[s]) for s in (0, 1)]
    ankle = [np.concatenate([gait.ankle_xy[s], gait.ankle_z[s][:, None]], axis=1) for s in (0, 1)]

    # pelvis: horizontal from the smoothed support point, orientation from the feet
    centre = [ankle[s][:, :2] + np.einsum("nab,b->na", _rz(gait.yaw[s])[:, :2, :2], [0.04 * k, 0.0]) for s in (0, 1)]
    zmp = gait.weight[0][:, None] * centre[0] + gait.weight[1][:, None] * centre[1]
    pelvis_xy = _gauss(zmp, _SWAY_SIGMA, fps)
    mean_yaw = np.angle(np.exp(1j * (gait.yaw[0] - _TOE_OUT)) + np.exp(1j * (gait.yaw[1] + _TOE_OUT)))
    heading = _gauss(np.unwrap(mean_yaw), 0.3, fps)
    rel = np.einsum("nba,nb->na", _rz(heading)[:, :2, :2], ankle[0][:, :2] - ankle[1][:, :2])
    fore_aft = _gauss(rel[:, 0], 0.05, fps) / k  # left ankle ahead of the right, m (scale 1)
    crouch = commands.crouch
    pelvis_yaw = heading - 0.15 * fore_aft  # the hip of the forward leg leads: about ±4° at 0.7 m steps
    pelvis_roll = -0.06 * (gait.swing_bump[0] - gait.swing_bump[1])
    pelvis_pitch = 0.03 + 0.25 * crouch
    R_pelvis = _rz(pelvis_yaw) @ _ry(pelvis_pitch) @ _rx(_gauss(pelvis_roll, 0.04, fps))

    # pelvis height: nominal (lowered by crouching) but never beyond what the legs reach
    hip_off = [sk.offsets[idx("LeftUpperLeg")], sk.offsets[idx("RightUpperLeg")]]
    leg = sk.thigh + sk.shank
    # near full extension the knee angle is very sensitive to height: 2 mm of drop bend it ~8°
    speed = np.linalg.norm(np.gradient(pelvis_xy, 1.0 / fps, axis=0), axis=1)
    z_nom = sk.standing_pelvis_height - k * (0.002 + 0.006 * np.clip(speed / 1.2, 0.0, 1.0)) - _CROUCH_DROP * k * crouch
    z_max = np.full(n, np.inf)
    for s in (0, 1):
        hip_rel = R_pelvis @ hip_off[s]
        dxy = np.linalg.norm(pelvis_xy + hip_rel[:, :2] - ankle[s][:, :2], axis=1)
        reach = np.sqrt(np.clip((0.997 * leg) ** 2 - dxy**2, 0.0, None))
        z_max = np.minimum(z_max, ankle[s][:, 2] + reach - hip_rel[:, 2])
    pelvis_z = np.minimum(_gauss(np.minimum(z_nom, z_max), 0.08, fps), z_max)
    pelvis = np.concatenate([pelvis_xy, pelvis_z[:, None]], axis=1)
    R[:, idx("Pelvis")] = R_pelvis

    clipped = np.zeros(n, bool)
    for s, (thigh, shank, foot, toe) in enumerate((("LeftUpperLeg", "LeftLowerLeg", "LeftFoot", "LeftToe"),
                                                   ("RightUpperLeg", "RightLowerLeg", "RightFoot", "RightToe"))):
        hip = pelvis + R_pelvis @ hip_off[s]
        fwd = R_foot[s][:, :, 0].copy()
        fwd[:, 2] = 0.0
        fwd /= np.linalg.norm(fwd, axis=1, keepdims=True)
        R_t, R_s, c = _leg_ik(hip, ankle[s], fwd, sk.thigh, sk.shank)
        clipped |= c
        R[:, idx(thigh)], R[:, idx(shank)], R[:, idx(foot)] = R_t, R_s, R_foot[s]
        R[:, idx(toe)] = R_foot[s] @ _ry(gait.toe_rel[s])

    # thorax: counter-rotation, lean (more when crouched or fast), partial roll compensation
    lean = 0.05 + 0.03 * np.clip(speed, 0, 1.5) + 0.40 * crouch
    R_t8 = _rz(heading + 0.2 * fore_aft) @ _ry(lean) @ _rx(-0.3 * _gauss(pelvis_roll, 0.04, fps))
    R[:, idx("T8")] = R_t8
    for name, f in (("L5", 0.25), ("L3", 0.5), ("T12", 0.75)):
        R[:, idx(name)] = _slerp(R_pelvis, R_t8, f)
    R_head = _rz(_gauss(heading, 0.35, fps)) @ _ry(0.06 + 0.08 * crouch)
    R[:, idx("Head")] = R_head
    R[:, idx("Neck")] = _slerp(R_t8, R_head, 0.5)

    # arms: counter-phase swing driven by the feet's fore-aft separation in the heading frame
    swing_gain = 0.45
    for side, (clav, upper, fore, hand, sign) in enumerate((("LeftShoulder", "LeftUpperArm", "LeftForeArm", "LeftHand", 1.0),
                                                            ("RightShoulder", "RightUpperArm", "RightForeArm", "RightHand", -1.0))):
        flex = 0.05 + 0.25 * crouch + swing_gain * (-sign) * fore_aft
        flex = _gauss(flex, 0.08, fps)  # the arms lag a little
        R_ua = R_t8 @ _rx(sign * 0.10) @ _ry(-flex)
        elbow = 0.30 + 0.35 * np.clip(flex, 0.0, None) + 0.25 * crouch
        R_fa = R_ua @ _ry(-elbow)
        R[:, idx(clav)], R[:, idx(upper)], R[:, idx(fore)] = R_t8, R_ua, R_fa
        R[:, idx(hand)] = R_fa @ _ry(-0.1)
    for j, p in enumerate(sk.parents):
        if sk.is_end_site[j]:
            R[:, j] = R[:, p]

    positions = chain_positions(sk.parents, sk.offsets, pelvis, R)
    t = commands.t
    motion = HumanMotion(t=t, names=sk.names, parents=sk.parents, positions=positions, orientations=R,
                         offsets=sk.offsets, is_end_site=sk.is_end_site, segment_map=SEGMENT_MAPS["xsens"],
                         source=f"synthetic {kind}{' crouched' if crouched else ''} (seed {seed})",
                         metadata={"format": "synthetic", "height": height})
    contact, flat = gait.contact.T.copy(), gait.flat.T.copy()
    stats = _gait_stats(gait, contact, fps)
    stats["ik_clipped_frames"] = int(clipped.sum())
    return SynthClip(motion=motion, commands=commands, contact=contact, flat=flat, standing=gait.standing.copy(),
                     footsteps=gait.footsteps, kind=kind, crouched=crouched, seed=seed, stats=stats)


def _gait_stats(gait: _Gait, contact: np.ndarray, fps: int) -> dict:
    """Mean step length, cadence and double-support share of the walking frames."""
    steps = gait.footsteps
    walking = ~gait.standing
    if len(steps) < 3 or walking.sum() < fps:
        return {"step_length_m": float("nan"), "step_width_m": float("nan"), "cadence_spm": float("nan"),
                "double_support": float("nan")}
    pos = np.array([[s["x"], s["y"]] for s in steps])
    yaw = np.array([s["yaw"] + (_TOE_OUT if s["side"] == "right" else -_TOE_OUT) for s in steps])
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


def generate_clip(kind: str = "mixed", duration: float = 20.0, seed: int = 0, crouched: bool = False,
                  height: float = 1.75, fps: int = FPS) -> SynthClip:
    """One synthetic clip of ``kind`` (one of :data:`KINDS`), ``duration`` seconds at ``fps``.

    ``crouched=True`` adds crouched walking and crouch↔upright transitions (thesis Table 6.1).
    Deterministic for a seed.
    """
    if not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed must be an integer; got {type(seed).__name__}")
    rng = np.random.default_rng([int(seed), KINDS.index(kind) if kind in KINDS else 99, int(crouched)])
    commands = joystick_commands(kind, duration, rng, fps=fps, crouch=crouched)
    return synthesize(commands, rng, height=height, kind=kind, crouched=crouched, seed=int(seed))


# -------------------------------------------------------------------------------------------------
# dataset
# -------------------------------------------------------------------------------------------------


def dataset_plan(scale: float = 1.0, crouching: bool = True) -> list[tuple[str, bool, float]]:
    """(kind, crouched, seconds) of each clip of the dataset: Table 5.1 (and 6.1) durations × ``scale``."""
    if not scale > 0:
        raise ValueError(f"scale must be positive; got {scale}")
    plan = [(kind, False, max(6.0, 60.0 * m * scale)) for kind, m in TABLE_5_1_MINUTES.items()]
    if crouching:
        plan += [(kind, True, max(6.0, 60.0 * m * scale)) for kind, m in TABLE_6_1_MINUTES.items()]
    return plan


def default_dataset_dir(seed: int = 0) -> Path:
    """Where ``adherent-lite synth-mocap`` writes the dataset by default (a cache directory)."""
    from adherent_lite.budget import cache_dir

    return cache_dir("mocap", f"synthetic_seed{int(seed)}")


def generate_dataset(out_dir: str | os.PathLike | None = None, seed: int = 0, scale: float = 1.0,
                     crouching: bool = True, progress: bool | None = None) -> list[Path]:
    """Write the synthetic dataset (one BVH + JSON sidecar per row of Tables 5.1/6.1) to ``out_dir``.

    ``scale`` shrinks every duration (1.0 = the thesis sizes, about 85 minutes in all). Returns the
    BVH paths. Deterministic for a seed.
    """
    from tqdm import tqdm

    out = Path(out_dir) if out_dir is not None else default_dataset_dir(seed)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for kind, crouched, seconds in tqdm(dataset_plan(scale, crouching), desc="synthetic mocap",
                                        disable=None if progress is None else not progress):
        clip = generate_clip(kind, seconds, seed=seed, crouched=crouched)
        paths.append(clip.save(out / f"{'crouch_' if crouched else ''}{kind}.bvh"))
    return paths


def dataset_summary(items) -> list[dict]:
    """Rows of the Table 5.1/6.1 analogue from clips or from saved BVH paths (read their sidecars)."""
    rows = []
    for item in items:
        if isinstance(item, SynthClip):
            rows.append(item.summary())
        else:
            sidecar = Path(item).with_suffix(".json")
            if not sidecar.is_file():
                raise FileNotFoundError(f"{sidecar} not found (written by SynthClip.save)")
            facts = json.loads(sidecar.read_text())
            rows.append({k: v for k, v in facts.items() if k not in ("footsteps", "kind", "crouched", "seed")})
    return rows


def synth_mocap_main(argv=None) -> int:
    """``adherent-lite synth-mocap``: write the synthetic dataset (BVH at 60 Hz) and print its table."""
    parser = argparse.ArgumentParser(prog="adherent-lite synth-mocap", description=synth_mocap_main.__doc__)
    parser.add_argument("--out", default=None, help="output folder (default: the cache directory "
                                                    "~/.cache/adherent_lite/mocap/synthetic_seed<SEED>)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--scale", type=float, default=1.0,
                        help="fraction of the thesis durations of Tables 5.1/6.1 (default 1.0, ~85 min)")
    parser.add_argument("--no-crouching", action="store_true", help="skip the Table 6.1 crouching clips")
    parser.add_argument("--clip", default=None, metavar="KIND",
                        help=f"write a single clip of this kind ({', '.join(KINDS)}) to --out (a .bvh path)")
    parser.add_argument("--duration", type=float, default=20.0, help="seconds, with --clip (default 20)")
    parser.add_argument("--crouched", action="store_true", help="with --clip: a crouching clip")
    args = parser.parse_args(argv)
    if args.clip is not None:
        if args.out is None or not args.out.endswith(".bvh"):
            parser.error("--clip needs --out PATH.bvh")
        clip = generate_clip(args.clip, args.duration, seed=args.seed, crouched=args.crouched)
        print(f"wrote {clip.save(args.out)} ({clip.motion.n_frames} frames)")
        return 0
    paths = generate_dataset(args.out, seed=args.seed, scale=args.scale, crouching=not args.no_crouching)
    print(f"{'file':24s} {'min':>6s} {'frames':>7s} {'stops':>5s} {'trans':>5s}")
    for path, row in zip(paths, dataset_summary(paths)):
        print(f"{path.name:24s} {row['duration_min']:6.2f} {row['datapoints']:7d} {row['stops']:5d} {row['transitions']:5d}")
    return 0
