"""Why a 200 N push needs a step: the capture point (DCM) after a push, against the feet (ours).

Taught in book/06_push_recovery.ipynb, next to the Fig. 4.5 success maps. A push of impulse J
on a robot of mass m changes its CoM velocity by about J/m; in the LIP (thesis §1.3.1, Eq. 1.3.12)
the divergent component of motion ξ = x + ẋ/ω (Eq. 1.3.16, b = 1/ω) jumps by J/(mω), ω = √(g/z). While ξ stays inside the
support polygon, moving the ZMP inside the feet (the ankle strategy) can bring the robot to rest;
once ξ leaves it, only a change of angular momentum (hip strategy) or a new support (a step) can.
The thesis' training push, 200 N for 0.2 s on the 33 kg iCub, is a 1.21 m/s velocity change:
ξ jumps by about 0.27 m, more than the feet's half-length (~0.08 m from the ankle to the toe).

:func:`dcm_excursion` measures it on the simulated robot: the protocol of
:func:`~adherent_lite.envs.evaluation.evaluate_planar_pushes` (2° start, push at 3 s), recording
where the measured ξ (horizontal) is when the push ends, against the polygon of both soles as they
were when it started.

How far outside a step sequence can still bring ξ back is :func:`capturable_excursion`, the LIP's
N-step capturability (Koolen et al. 2012, not in the thesis); :func:`hip_swing_time` is the pace
that the policy's joint-velocity bound (π rad/s, §4.2.1) sets for a step of a given length.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import numpy as np

from adherent_lite.checks import as_array, as_count, as_positive
from adherent_lite.envs.evaluation import as_policy, protocol_env, run_episode, run_trials, trial_seeds
from adherent_lite.envs.pushes import Push
from adherent_lite.envs.rewards import convex_hull_2d
from adherent_lite.lip import GRAVITY, dcm, omega_from_height


def polygon_signed_distance(point, polygon) -> float:
    """Euclidean distance [m] of a planar ``point`` from a convex ``polygon`` (K ≥ 3 vertices,
    counter-clockwise, e.g. :func:`~adherent_lite.envs.rewards.convex_hull_2d`): positive outside,
    negative inside (minus the distance to the nearest edge).

    >>> square = [[0, 0], [1, 0], [1, 1], [0, 1]]
    >>> polygon_signed_distance([0.5, 0.25], square), polygon_signed_distance([2.0, 0.5], square)
    (-0.25, 1.0)
    """
    p = as_array(point, (2,), "point")
    hull = as_array(polygon, ("K", 2), "polygon")
    if len(hull) < 3:
        raise ValueError(f"polygon needs at least 3 vertices; got {len(hull)}")
    a, b = hull, np.roll(hull, -1, axis=0)
    edge = b - a
    length = np.linalg.norm(edge, axis=1)
    if np.any(length == 0):
        raise ValueError("polygon has repeated vertices")
    if np.sum(a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1]) <= 0:
        raise ValueError("polygon must be counter-clockwise (positive area)")
    cross = (edge[:, 0] * (p[1] - a[:, 1]) - edge[:, 1] * (p[0] - a[:, 0])) / length
    if np.all(cross >= 0):  # inside (or on the boundary)
        return -float(cross.min())
    t = np.clip(np.einsum("ij,ij->i", p - a, edge) / length ** 2, 0.0, 1.0)
    return float(np.min(np.linalg.norm(a + t[:, None] * edge - p, axis=1)))


def lip_dcm_jump(magnitude: float, duration: float, mass: float, com_height: float,
                 gravity: float = GRAVITY) -> float:
    """The LIP's prediction [m]: an impulse magnitude × duration on the whole mass moves ξ by
    J / (m ω), ω = √(g / z).

    >>> round(lip_dcm_jump(200.0, 0.2, 33.0, 0.53), 3)
    0.282
    """
    impulse = as_positive(magnitude, "magnitude", allow_zero=True) * as_positive(duration, "duration")
    return impulse / as_positive(mass, "mass") / omega_from_height(com_height, gravity)


def capturable_excursion(step_length: float, step_time: float, com_height: float, n_steps: int | None = None,
                         gravity: float = GRAVITY) -> float:
    """The largest excursion e [m] of ξ beyond the stance sole's edge that ``n_steps`` steps (None:
    any number) can still bring back inside a sole, in the LIP with the ZMP held at that edge.

    Each step lasts ``step_time`` T and lands ``step_length`` l (ankle to ankle, along ξ's direction)
    ahead of the stance ankle, the soles alike. During a step ξ moves away from the ZMP as
    ξ̇ = ω (ξ − x_ZMP) (Eq. 1.3.25), so the excursion grows by exp(ωT); the landing takes l off it.
    Landing with ξ on the new sole (e ≤ 0) ends the fall (the ZMP can then be put on ξ). So
    e_N = (e_{N−1} + l) q with q = exp(−ωT), e_0 = 0:

        e_N = l q (1 − q^N) / (1 − q),      e_∞ = l q / (1 − q).

    >>> round(capturable_excursion(0.3, 0.3, 0.53), 3), round(capturable_excursion(0.3, 0.3, 0.53, n_steps=1), 3)
    (0.114, 0.083)
    """
    length = as_positive(step_length, "step_length")
    q = np.exp(-omega_from_height(com_height, gravity) * as_positive(step_time, "step_time"))
    if n_steps is None:
        return float(length * q / (1.0 - q))
    return float(length * q * (1.0 - q ** as_count(n_steps, "n_steps")) / (1.0 - q))


def hip_swing_time(step_length: float, leg_length: float, max_joint_velocity: float = np.pi) -> float:
    """Time [s] for the swing hip to turn through 2 asin(l / 2L), the angle between two straight
    legs of length ``leg_length`` L (hip to ankle) whose ankles are ``step_length`` l apart, at
    ``max_joint_velocity`` [rad/s] (the policy's action bound, §4.2.1). A pace, not a bound: a
    pitching pelvis or bending knees change the angle the hip has to turn.

    >>> round(hip_swing_time(0.3, 0.437), 3)
    0.223
    """
    length, leg = as_positive(step_length, "step_length"), as_positive(leg_length, "leg_length")
    if length >= 2.0 * leg:
        raise ValueError(f"step_length {length} m is out of reach of two legs of {leg} m")
    return float(2.0 * np.arcsin(length / (2.0 * leg)) / as_positive(max_joint_velocity, "max_joint_velocity"))


@dataclass
class DcmExcursion:
    """Per (magnitude, direction): ``excursion`` [m], the signed distance of the measured ξ from
    :func:`feet_polygon` (as it was when the push started) when the push ends (positive: outside);
    ``fell``; ``feet_depth`` [m], the signed distance of ξ when the push starts (negative: inside);
    and per magnitude ``lip_jump`` [m], :func:`lip_dcm_jump` for the robot's mass and CoM height."""

    magnitudes: np.ndarray
    angles: np.ndarray
    excursion: np.ndarray
    fell: np.ndarray
    feet_depth: np.ndarray
    lip_jump: np.ndarray


def feet_polygon(env) -> np.ndarray:
    """The convex hull (K, 2) of both sole rectangles of ``env``'s robot, as they are now: the
    largest region the ZMP can be moved to without a step (whatever part of the soles touches)."""
    from adherent_lite.kinematics import Kinematics

    H, s, _ = env.sim.state()
    kin = Kinematics.from_robot(env.robot).update(H, s)
    corners = [kin.frame_pose(r.frame) @ np.c_[r.corners(), np.ones(4)].T
               for r in (env.robot.sole_rectangle(f) for f in ("left", "right"))]
    return convex_hull_2d(np.hstack(corners)[:2].T)


def _excursion_trial(env, policy, seed, options, push_time: float, duration: float) -> dict:
    """One :func:`dcm_excursion` cell (a :func:`~adherent_lite.envs.evaluation.run_trials` trial): ξ's
    signed distance from the feet when the push starts (``before``) and ends (``after``), the CoM
    height ``z`` at its start, the robot's ``mass`` and whether it ``fell``."""
    state = {}

    def record(env, obs, info):
        m, t = env.measurements, info["time"]
        if "hull" not in state and t >= push_time - 1e-9:
            state.update(hull=feet_polygon(env), z=m.com_position[2])
            state["omega"] = omega_from_height(state["z"])
            state["before"] = polygon_signed_distance(dcm(m.com_position[:2], m.com_velocity[:2], state["omega"]),
                                                      state["hull"])
        if "hull" in state and "after" not in state and t >= push_time + duration - 1e-9:
            state["after"] = polygon_signed_distance(dcm(m.com_position[:2], m.com_velocity[:2], state["omega"]),
                                                     state["hull"])

    out = run_episode(env, policy, seed=seed, options=options, callback=record)
    return {"fell": out["fell"], "mass": env.robot.mass, **{k: state[k] for k in ("before", "after", "z") if k in state}}


def dcm_excursion(policy, magnitudes=(50, 100, 200), directions: int = 8, friction: float = 1.0, seed: int = 0,
                  duration: float = 0.2, push_time: float = 3.0, settle: float = 1.0, joint_noise_deg: float = 2.0,
                  env_kwargs: dict | None = None, workers: int = 1) -> DcmExcursion:
    """Measured ξ after planar pushes on the base (module docstring), one trial per cell from the
    initial state of :func:`~adherent_lite.envs.evaluation.evaluate_planar_pushes`' first trial:
    its signed distance from :func:`feet_polygon` when the push starts and when it ends; the
    episode then runs ``settle`` s more to tell whether the robot fell. ``workers``: processes, as
    in :func:`~adherent_lite.envs.evaluation.run_trials` (same results)."""
    mags = np.atleast_1d(as_array(magnitudes, [(...,)], "magnitudes")).astype(float)
    if mags.ndim != 1 or mags.size == 0 or np.any(mags < 0):
        raise ValueError(f"magnitudes must be a non-empty list of forces >= 0 N; got {magnitudes!r}")
    directions = as_count(directions, "directions")
    settle = as_positive(settle, "settle")
    as_policy(policy)
    angles = 2.0 * np.pi * np.arange(directions) / directions
    make_env = partial(protocol_env, friction, joint_noise_deg, push_time + duration + settle, env_kwargs)
    (trial_seed,) = trial_seeds(seed, 1)
    jobs = [(trial_seed, {"pushes": [Push(push_time, duration, (mag * np.cos(th), mag * np.sin(th), 0.0), "root_link")]
                          if mag > 0 else []}) for mag in mags for th in angles]
    outs = run_trials(make_env, policy, jobs, workers, trial=partial(_excursion_trial, push_time=push_time,
                                                                     duration=duration))
    shape = (len(mags), directions)
    fell = np.reshape([o["fell"] for o in outs], shape)
    excursion = np.reshape([o.get("after", np.nan) for o in outs], shape)
    depth = np.reshape([o["before"] if "after" in o else np.nan for o in outs], shape)
    jump = np.zeros(len(mags))
    for i, mag in enumerate(mags):
        for o in outs[i * directions:(i + 1) * directions]:
            if "after" in o:
                jump[i] = lip_dcm_jump(mag, duration, o["mass"], o["z"])
    return DcmExcursion(mags, angles, excursion, fell, depth, jump)
