"""Joystick-like walking commands for the synthetic gait (step 1 of :mod:`adherent_lite.mocap.synth`).

Taught in ``book/07_mocap_and_retargeting.ipynb``. :func:`joystick_commands` draws, segment by
segment, a planar velocity in the body frame, a yaw rate with a slow wander (continuous steering,
as in the thesis dataset of §5.2.1), stops, and for crouched sets a crouch level (§6.3.1); the
commands are low-pass filtered like a thumb on a stick and have a small dead zone.

Where the numbers come from: the forward and backward speeds from human gait measurements (cited
at each constant); the other speeds and the steering are chosen (said at each); the segment and
stop lengths are chosen so that the stop and transition rates land near those of Tables 5.1 and
6.1 (measured, seed 0, version 2 clips, on 8.2 min forward and 30.5 min mixed clips: 4.3 and 3.9
stops per minute against the thesis's 3.0 and 2.5; on 3.8 min crouched forward and 11.4 min
crouched mixed clips: 8.4 and 7.6 transitions per minute against 10.5 and 5.6).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adherent_lite.checks import as_choice, as_real

FPS = 60
"""Frame rate of the synthetic clips, Hz: the rate of the Xsens suit and of the thesis dataset (§5.2.1, Table 5.1)."""
KINDS = ("forward", "backward", "side", "diagonal", "mixed")
"""Walking patterns of thesis Table 5.1 (``"mixed"`` draws one of the other four per segment)."""

FORWARD_SPEED = (0.5, 1.5)
"""Forward walking speed range, m/s: slow to brisk adult walking around the comfortable ~1.3–1.4 m/s
(Bohannon 1997, "Comfortable and maximum walking speed of adults aged 20–79 years")."""
BACKWARD_SPEED = (0.3, 0.8)
"""Backward walking speed range, m/s: people walk backwards markedly slower, with shorter steps,
than forwards (Laufer 2005, "Effect of age on characteristics of forward and backward gait at
preferred and accelerated walking speed")."""
SIDE_SPEED = (0.2, 0.45)
"""Side-stepping speed range, m/s: chosen so that side steps open the feet moderately (measured on a
9.45 min side clip, seed 0: mean step width 0.29 m at 77 steps/min)."""
DIAGONAL_SPEED = (0.3, 0.8)
"""Diagonal walking speed range, m/s (headings ±45°, ±135°): chosen between the side and forward ranges."""
YAW_RATE = {"forward": 0.35, "backward": 0.25, "side": 0.15, "diagonal": 0.15}
"""Largest steady yaw rate of a segment, rad/s, per pattern: chosen so that forward walking steers
through ~20°/s (a quarter turn in under 5 s) and the sideways patterns mostly keep their heading."""
WANDER_AMPLITUDE = (0.05, 0.2)
"""Amplitude range of the slow sinusoidal steering wander, rad/s (the "continuously changing the
steering direction" of §5.2.1); scaled by :data:`WANDER_SIDEWAYS` for side and diagonal walking."""
WANDER_PERIOD = (3.0, 8.0)
"""Period range of the steering wander, s: slower than a step cycle (~1 s), faster than a segment."""
WANDER_SIDEWAYS = 0.4
"""Fraction of the wander kept by side and diagonal walking: chosen so that they keep their heading."""

SEGMENT_DURATION = (2.5, 5.0)
"""Duration range of a walking segment, s: at least two or three gait cycles at one command."""
STOP_DURATION = (3.0, 6.0)
"""Duration range of a commanded stop, s. The filtered command takes about a second to decay, so
the subject then stands still for 2–5 s: long enough that the 2 s feature window of the MANN
(1 s past, 1 s future, thesis §5.4.1) sees standing from end to end. With 1.5–3 s stops (the first
choice) fewer than 0.01 % of the training windows were still, and the network never learned to
stand (it kept stepping when told to stop)."""
STOP_PROBABILITY = 0.35
"""Chance that a segment after a walking one is a stop: chosen with :data:`SEGMENT_DURATION` so that
the stop rate is near that of Table 5.1 (see the module docstring for the measured rates)."""
STAND_START, STAND_END = 3.0, 3.0
"""Seconds of standing still at the start and at the end of every clip (each thesis sequence
starts and ends standing, Fig. 5.10), long enough to fill the MANN's 2 s window (see
:data:`STOP_DURATION`); a short clip stands at most :data:`STAND_SHARE` of its duration at each end."""
STAND_SHARE = 0.15
"""Largest share of a clip's duration standing at each end: a few-second clip (the tests', the
dataset's 6 s minimum) still walks most of the time."""

CROUCH_LEVEL = (0.6, 1.0)
"""Range of the crouch level of a crouched segment (1 = the deepest crouch of :mod:`~adherent_lite.mocap.synth.pose`)."""
CROUCH_START_PROBABILITY = 0.5
"""Chance that a crouched clip starts crouched: half of the clips start each way."""
CROUCH_TOGGLE_PROBABILITY = 0.7
"""Chance that a walking segment of a crouched clip toggles crouching: chosen so that the
transition rate is near that of Table 6.1 (measured rates in the module docstring)."""

STICK_TAU = 0.35
"""Time constant of each of the two cascaded low-pass filters on velocity and yaw rate, s: a
critically damped response that reaches a new command in about a second, like a thumb on a stick."""
CROUCH_SLOWER = 0.3
"""Relative slowing of the commanded planar velocity at full crouch: crouched walking is slower
(chosen). With :data:`~adherent_lite.mocap.synth.gait.CROUCH_SHORTER_STEPS`, measured on a 120 s
crouched forward clip, seed 0, crouched vs upright walking: 0.59 vs 0.76 m/s, 0.44 vs 0.55 m between
consecutive footprints, 85 vs 88 steps/min (before these two constants, which replaced a 15 %
lengthening of the step period: 0.78 vs 0.78 m/s, 0.62 vs 0.56 m, 79 vs 87 steps/min, i.e. longer
crouched steps)."""
CROUCH_TAU = 0.45
"""Time constant of the crouch-level filters, s: a crouch transition takes about a step cycle or two."""
DEADZONE_V = 0.08
"""Dead zone of the planar velocity command, m/s: the filtered command decays to exactly zero at a
stop instead of creeping (a joystick's dead zone)."""
DEADZONE_W = 0.10
"""Dead zone of the yaw-rate command, rad/s (same reason as :data:`DEADZONE_V`)."""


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
    """``v`` shrunk toward zero by ``width`` in norm (rows of a 2-D array, or each entry of a 1-D one)."""
    norm = np.linalg.norm(v, axis=-1, keepdims=True) if v.ndim > 1 else np.abs(v)
    gain = np.clip(norm - width, 0.0, None) / np.maximum(norm, 1e-12)
    return v * gain


def _segment_target(kind: str, rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """Body-frame velocity and steady yaw rate of one walking segment of ``kind`` (one of ``KINDS[:4]``)."""
    w = YAW_RATE[kind]
    if kind == "forward":
        return np.array([rng.uniform(*FORWARD_SPEED), 0.0]), rng.uniform(-w, w)
    if kind == "backward":
        return np.array([-rng.uniform(*BACKWARD_SPEED), 0.0]), rng.uniform(-w, w)
    if kind == "side":
        return np.array([0.0, rng.choice([-1.0, 1.0]) * rng.uniform(*SIDE_SPEED)]), rng.uniform(-w, w)
    angle = np.radians(rng.choice([45.0, 135.0, -45.0, -135.0]))  # diagonal
    speed = rng.uniform(*DIAGONAL_SPEED)
    return speed * np.array([np.cos(angle), np.sin(angle)]), rng.uniform(-w, w)


def joystick_commands(kind: str, duration: float, rng: np.random.Generator, fps: int = FPS,
                      crouch: bool = False, stop_probability: float = STOP_PROBABILITY) -> Commands:
    """A random command sequence of the structure of thesis Table 5.1 (or 6.1 with ``crouch``).

    Segments of 2.5–5 s each hold a target velocity of the given ``kind`` (``"mixed"`` draws a
    kind per segment) and a yaw rate plus a slow sinusoidal wander; with ``stop_probability`` a
    segment is a 1.5–3 s stop instead. With ``crouch`` the crouch level toggles between upright
    (0) and crouched (0.6–1) at most segment changes, so transitions happen while stepping. Each
    clip starts and ends with the subject standing still.
    """
    as_choice(kind, "kind", KINDS)
    if not isinstance(rng, np.random.Generator):
        raise TypeError("rng must be a numpy.random.Generator (e.g. np.random.default_rng(0))")
    duration = as_real(duration, "duration (seconds)", low=4.0)
    stop_probability = as_real(stop_probability, "stop_probability", 0.0, 1.0, high_open=True)
    dt = 1.0 / fps
    n = int(round(duration * fps))
    t = np.arange(n) * dt
    vel = np.zeros((n, 2))
    yaw = np.zeros(n)
    crouch_level = np.zeros(n)
    kinds = np.full(n, "stand", dtype=object)
    level = float(rng.uniform(*CROUCH_LEVEL)) if crouch and rng.random() < CROUCH_START_PROBABILITY else 0.0
    k = int(min(STAND_START, STAND_SHARE * duration) * fps)
    crouch_level[:k] = level
    end = n - int(min(STAND_END, STAND_SHARE * duration) * fps)
    previous_stop = True
    while k < end:
        stop = (not previous_stop) and rng.random() < stop_probability
        length = int(round((rng.uniform(*STOP_DURATION) if stop else rng.uniform(*SEGMENT_DURATION)) * fps))
        sl = slice(k, min(k + length, end))
        if crouch and not stop and rng.random() < CROUCH_TOGGLE_PROBABILITY:
            level = 0.0 if level > 0 else float(rng.uniform(*CROUCH_LEVEL))
        crouch_level[sl] = level
        if not stop:
            this_kind = str(rng.choice(KINDS[:4])) if kind == "mixed" else kind
            v, w = _segment_target(this_kind, rng)
            vel[sl] = v
            wander = rng.uniform(*WANDER_AMPLITUDE) * np.sin(2 * np.pi * t[sl] / rng.uniform(*WANDER_PERIOD)
                                                            + rng.uniform(0, 2 * np.pi))
            yaw[sl] = w + wander * (1.0 if this_kind in ("forward", "backward") else WANDER_SIDEWAYS)
            kinds[sl] = this_kind
        previous_stop = stop
        k += length
    crouch_level[end:] = level
    vel = _deadzone(np.stack([_lowpass(vel[:, i], STICK_TAU, dt) for i in range(2)], axis=1), DEADZONE_V)
    yaw = _deadzone(_lowpass(yaw, STICK_TAU, dt), DEADZONE_W)
    crouch_level = np.clip(_lowpass(crouch_level, CROUCH_TAU, dt), 0.0, 1.0)
    vel *= 1.0 - CROUCH_SLOWER * crouch_level[:, None]
    return Commands(t=t, velocity=vel, yaw_rate=yaw, crouch=crouch_level, kind=kinds.astype(str))
