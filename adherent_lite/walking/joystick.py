"""Joystick scripts and the nominal trajectories they produce (thesis §5.4 user input, §6.4.3 nominal v, f).

Taught in ``book/09_adherent_walking.ipynb``.

A :class:`JoystickScript` is a list of ``(start time [s], motion direction, facing direction[, crouch])``,
both directions 2D in the robot's local frame (x forward, y left), held until the next entry; a zero
motion direction means "stand"; the optional ``crouch`` is the crouch button of thesis §6.3.2
(default False). :meth:`JoystickScript.at` and :meth:`JoystickScript.crouch_at` give the input at any time.

Two sources turn a script into footsteps:

* the trained MANN (:func:`mann_trajectory`, :class:`~adherent_lite.mann.TrajectoryGenerator` at
  60 Hz; weights shipped in ``data/mann/``, ``adherent_lite.mann.load_pretrained_mann``), the
  whole-body trajectory of ADHERENT and the default of :func:`~adherent_lite.walking.simulate_walking`;
* :func:`nominal_footsteps`, a plain footstep plan at the thesis' nominal step sizes and
  speeds of iCub v2.7 (§6.4.3: forward f 28 cm at v 0.525 m/s, backward 19.5 cm at 0.175 m/s, side
  17.5 cm at 0.24 m/s), f being a swing foot's displacement and a step lasting f / v (swing plus the
  following double support, a third of it).
"""

from __future__ import annotations

import math

import numpy as np

from adherent_lite.checks import as_array, as_positive
from adherent_lite.control import Footstep

NOMINAL = {"forward": (0.28, 0.525), "backward": (0.195, 0.175), "side": (0.175, 0.24)}
"""Nominal (step size f [m], speed v [m/s]) of the thesis' iCub v2.7 walking patterns (§6.4.3)."""
DS_FRACTION = 1.0 / 3.0
MAX_TURN_PER_STEP = math.radians(15.0)

__all__ = ["JoystickScript", "nominal_footsteps", "mann_trajectory", "NOMINAL"]


class JoystickScript:
    """Joystick inputs held piecewise constant: ``entries`` = [(start, motion, facing), ...].

    >>> js = JoystickScript([(0.0, (0, 0), (1, 0)), (1.0, (1, 0), (1, 0))])
    >>> js.at(1.5)
    (array([1., 0.]), array([1., 0.]))
    >>> JoystickScript([(0.0, (0, 0))])
    Traceback (most recent call last):
    ...
    ValueError: entries[0] must be (start time, motion_direction (2,), facing_direction (2,)[, crouch bool]); got (0.0, (0, 0))
    """

    def __init__(self, entries):
        if isinstance(entries, (str, bytes)) or not hasattr(entries, "__len__") or len(entries) == 0:
            raise ValueError(f"entries must be a non-empty list of (start time, motion, facing[, crouch]); got {entries!r}")
        parsed, crouch = [], []
        for i, e in enumerate(entries):
            if not isinstance(e, (tuple, list)) or len(e) not in (3, 4):
                raise ValueError(f"entries[{i}] must be (start time, motion_direction (2,), facing_direction (2,)"
                                 f"[, crouch bool]); got {e!r}")
            start = as_positive(e[0], f"entries[{i}] start", allow_zero=True)
            motion = as_array(e[1], (2,), f"entries[{i}] motion_direction")
            facing = as_array(e[2], (2,), f"entries[{i}] facing_direction")
            if np.linalg.norm(motion) > 1 + 1e-9 or np.linalg.norm(facing) == 0:
                raise ValueError(f"entries[{i}]: motion_direction must have norm <= 1 and facing_direction be non-zero")
            if len(e) == 4 and not isinstance(e[3], (bool, np.bool_)):
                raise ValueError(f"entries[{i}]: the 4th field, the crouch button, must be True or False; got {e[3]!r}")
            parsed.append((start, motion, facing / np.linalg.norm(facing)))
            crouch.append(bool(e[3]) if len(e) == 4 else False)
        if parsed[0][0] != 0.0 or any(b[0] <= a[0] for a, b in zip(parsed, parsed[1:])):
            raise ValueError("entries must start at 0 s and have strictly increasing start times")
        self.entries = parsed
        self.crouch = tuple(crouch)

    def _entry(self, t: float) -> int:
        return max(i for i, e in enumerate(self.entries) if e[0] <= t or i == 0)

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(motion direction, facing direction) in force at time ``t``."""
        current = self.entries[self._entry(t)]
        return current[1].copy(), current[2].copy()

    def crouch_at(self, t: float) -> bool:
        """The crouch button (the optional 4th field of an entry, default False) at time ``t``."""
        return self.crouch[self._entry(t)]

    @property
    def crouches(self) -> bool:
        """Whether the button is pressed anywhere in the script (it then needs the crouching MANN)."""
        return any(self.crouch)


def _step_size_and_duration(motion: np.ndarray) -> tuple[float, float]:
    """Nominal (f, f / v) for a local motion direction: forward/backward/side blended by direction."""
    mx, my = motion
    fwd = NOMINAL["forward"] if mx >= 0 else NOMINAL["backward"]
    w_side = abs(my) / (abs(mx) + abs(my))
    f = (1 - w_side) * fwd[0] + w_side * NOMINAL["side"][0]
    v = (1 - w_side) * fwd[1] + w_side * NOMINAL["side"][1]
    return f * np.linalg.norm(motion), f / v


def nominal_footsteps(script: JoystickScript, duration, *, step_width=0.14, initial_ds=1.0,
                      time_scale=1.0) -> list[Footstep]:
    """A footstep plan following ``script`` at the nominal step sizes and speeds (module docstring).

    ``duration`` [s] of nominal time; the script is read at nominal time / ``time_scale`` (c_v of
    §6.4.3, so that its times are those of the scaled, simulated walk).

    Feet start side by side ``step_width`` apart at the origin facing +x. Each step the swing foot
    moves by f along the held motion direction (turning by at most 15° towards the facing
    direction); the foot on the side of a sideways motion leads. Steps stop when the motion
    direction is zero or ``duration`` is reached; a final step closes the feet.
    """
    if not isinstance(script, JoystickScript):
        raise TypeError(f"script must be a JoystickScript; got {type(script).__name__}")
    duration = as_positive(duration, "duration")
    half = step_width / 2
    yaw, mid = 0.0, np.zeros(2)
    contacts = {"left": [[(0.0, half), 0.0, 0.0, math.inf]], "right": [[(0.0, -half), 0.0, 0.0, math.inf]]}
    t, swing = initial_ds, None

    def rotation():
        return np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])

    def land(foot, xy, t_lift, T):
        contacts[foot][-1][3] = t_lift
        contacts[foot].append([tuple(xy), yaw, t_lift + T - DS_FRACTION * T, math.inf])

    def close_feet(t):  # the lagging foot steps beside the leading one
        side = half if swing == "left" else -half
        other = "right" if swing == "left" else "left"
        lead = np.array(contacts[other][-1][0]) + rotation() @ [0.0, 2 * side]
        T = _step_size_and_duration(np.array([1.0, 0.0]))[1]
        land(swing, lead, t, T)
        return t + T

    while t < duration:
        motion, facing = script.at(t / time_scale)
        if np.linalg.norm(motion) < 1e-6:
            if swing is not None:
                t, swing = close_feet(t), None
            t += 0.1
            continue
        f, T = _step_size_and_duration(motion)
        if swing is None:
            swing = "left" if motion[1] > 0 else "right"
        else:
            yaw += float(np.clip(math.atan2(facing[1], facing[0]), -MAX_TURN_PER_STEP, MAX_TURN_PER_STEP))
        mid = mid + rotation() @ motion * f / 2  # the swing foot moves f, the midline f / 2
        land(swing, mid + rotation() @ [0.0, half if swing == "left" else -half], t, T)
        t += T
        swing = "right" if swing == "left" else "left"
    if swing is not None:
        close_feet(t)
    return [Footstep(f, p, y, a, b) for f in contacts for p, y, a, b in contacts[f]]


def mann_trajectory(script: JoystickScript, duration, model=None, robot=None, time_scale=1.0):
    """The MANN-generated trajectory (60 Hz :class:`~adherent_lite.retarget.RetargetedTrajectory`)
    for ``script`` over ``duration`` seconds; ``model`` default ``load_pretrained_mann()``, or
    ``load_pretrained_mann(crouching=True)`` when the script presses the crouch button (recorded in
    the trajectory's ``metadata["crouch"]``); ``time_scale`` as in :func:`nominal_footsteps`.

    The network runs one sample a frame, on one torch thread (the caller's setting is restored
    after): measured on 2 busy cores, 9 s of forward walking took 5.6 s with torch's default 2
    threads and 1.0 s with one.
    """
    import torch

    from adherent_lite.mann import TrajectoryGenerator, load_pretrained_mann

    if not isinstance(script, JoystickScript):
        raise TypeError(f"script must be a JoystickScript; got {type(script).__name__}")
    duration = as_positive(duration, "duration")
    gen = TrajectoryGenerator(model if model is not None else load_pretrained_mann(crouching=script.crouches),
                              robot=robot)
    n = int(round(duration * 60))
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        for i in range(n):
            t = i / 60 / time_scale
            motion, facing = script.at(t)
            gen.step(motion_direction=motion, facing_direction=facing, crouch=script.crouch_at(t))
    finally:
        torch.set_num_threads(threads)
    return gen.trajectory()
