"""User input processing (thesis §5.4.2, Fig. 5.5): joystick directions → desired future
ground-projected base trajectory u = {P*, D*, V*}, and its blending with the network's
prediction, Eq. (5.4.3).

Taught in ``book/08_mann.ipynb``.

Inputs, both in the robot's local frame L (x forward, y left):

* the **motion direction** m, |m| ≤ 1 (an analog stick: its tilt). (0, 0) asks the robot to stop.
* the **facing direction** f, any non-zero vector (only its angle ϑ from the local forward axis
  counts); (0, 0) means "keep facing forward".

Processing:

1. **Positions P*** — a quadratic Bézier curve B(t) = (1−t)² P₀ + 2(1−t)t P₁ + t² P₂ from the current
   position P₀ = 0 to an end point on the asymmetric shape of Fig. 5.5: two semi-ellipses with the
   same horizontal (sideways) semi-axis 0.35 m and forward / backward semi-axes 0.4 m / 0.25 m.
   The end point is P₂ = (a·m_x, 0.35·m_y) with a = 0.4 for m_x ≥ 0 and 0.25 otherwise: on the
   ellipse for a fully tilted stick (|m| = 1), proportionally inside for a partial tilt. The control
   point P₁ lies on the forward axis at P₂'s forward coordinate pushed 1.6 cm further out (the
   original ADHERENT code's choice, not in the thesis), so the curve leaves along the current facing
   direction and bends towards P₂. P* takes r = 6 points of it at equal arc length, the j-th at
   j/r of the curve's length (the current point is not repeated), for the future times j·T/r of
   the T = 1 s window: the desired path is travelled at constant speed, like the steady walking of
   the data. (The thesis only says "subsampling"; sampling the Bézier parameter uniformly instead,
   as the original code does, makes the path decelerate towards P₂, and that code then rescales V*
   to a fixed 0.4 m/s.)
2. **Facing directions D*** — from the current one (local forward, angle 0) progressively to the
   desired angle ϑ: angle j·ϑ/r at the j-th point. ϑ is limited to [−π/4, π/4] for forward
   walking and to [−π/9, π/9] for backward or sideways walking ("forward" here: m_x ≥ |m_y|, the
   motion direction within 45° of the forward axis). A stop request forces ϑ = 0 (no turning on
   the spot, as in the original code).
3. **Velocities V*** — by differentiating P* in time: V*_j = (P*_j − P*_{j−1}) / (T/r), P*_0 = 0
   (a constant speed, the path length over T, along the chords).
4. **Blending** Ψ(a, a*, t, τ) = diag(1 − t^τ) a + diag(t^τ) a*, Eq. (5.4.3), with t the r values
   equally spaced in [0, 1] (so the first point keeps the network's prediction, the last takes
   the user's), τ_P = 1.5, τ_D = 1.3, τ_V = 1.3.

>>> u = desired_trajectory((1.0, 0.0), (1.0, 0.0))
>>> u.positions[-1].round(3).tolist(), u.directions[-1].tolist()
([0.4, 0.0], [1.0, 0.0])
"""

from __future__ import annotations

import functools
import math
import numbers
from dataclasses import dataclass

import numpy as np

from adherent_lite.checks import as_array, as_count, as_positive

SIDE_AXIS = 0.35       # m, horizontal semi-axis of both semi-ellipses (Fig. 5.5)
FORWARD_AXIS = 0.40    # m, upper semi-ellipse
BACKWARD_AXIS = 0.25   # m, lower semi-ellipse
CONTROL_OFFSET = 0.016  # m, Bézier control point beyond the end point's forward coordinate
MAX_FACING_FORWARD = math.pi / 4
MAX_FACING_OTHER = math.pi / 9
AXES = (FORWARD_AXIS, BACKWARD_AXIS, SIDE_AXIS)
TAU_P, TAU_D, TAU_V = 1.5, 1.3, 1.3
N_FUTURE = 6           # r = k/2
HORIZON = 1.0          # s, the future half of the 2 s window


@dataclass(frozen=True)
class DesiredTrajectory:
    """u = {P*, D*, V*} in the local frame: ``positions`` (r, 2) [m], ``directions`` (r, 2) unit
    vectors, ``velocities`` (r, 2) [m/s]; ``facing_angle`` is ϑ after the limits, ``stop`` whether
    the motion direction was (0, 0)."""

    positions: np.ndarray
    directions: np.ndarray
    velocities: np.ndarray
    facing_angle: float
    stop: bool


def plain_pair(value) -> tuple[float, float] | None:
    """A joystick direction as a pair of floats when it plainly is one ((2,) tuple, list or float
    array), to recognise a held stick; None otherwise (then it is checked and processed again)."""
    if type(value) is tuple and len(value) == 2 and type(value[0]) is float and type(value[1]) is float:
        return value
    if isinstance(value, np.ndarray):
        return (float(value[0]), float(value[1])) if value.shape == (2,) and value.dtype.kind == "f" else None
    if isinstance(value, (tuple, list)) and len(value) == 2 and all(
            isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_)) for v in value):
        return float(value[0]), float(value[1])
    return None


def check_motion_direction(motion_direction) -> np.ndarray:
    """m as a finite (2,) array with |m| ≤ 1 (1e-9 tolerance); ValueError naming it otherwise."""
    m = as_array(motion_direction, (2,), "motion_direction")
    norm = float(np.hypot(*m))
    if norm > 1.0 + 1e-9:
        raise ValueError(f"motion_direction must have norm <= 1 (a joystick tilt); got norm {norm:.4g}")
    return m / norm if norm > 1.0 else m


def quadratic_bezier(p0, p1, p2, t) -> np.ndarray:
    """Points (len(t), 2) of B(t) = (1−t)² p0 + 2(1−t)t p1 + t² p2.

    >>> quadratic_bezier((0, 0), (1, 0), (1, 1), [0.0, 0.5, 1.0]).tolist()
    [[0.0, 0.0], [0.75, 0.25], [1.0, 1.0]]
    """
    t = np.asarray(t, dtype=float)[:, None]
    p0, p1, p2 = (np.asarray(p, dtype=float) for p in (p0, p1, p2))
    return (1 - t) ** 2 * p0 + 2 * (1 - t) * t * p1 + t ** 2 * p2


@functools.lru_cache(maxsize=8)
def _dense_curve(n_dense: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The dense parameter t (n_dense,) of :func:`bezier_by_arc_length` and its Bernstein factors
    (1−t)², 2(1−t)t, t², computed once per size (read-only) and in the order
    :func:`quadratic_bezier` evaluates them, so that the curve comes out bit for bit the same."""
    t = np.linspace(0.0, 1.0, n_dense)
    arrays = (t, (1 - t) ** 2, 2 * (1 - t) * t, t ** 2)
    for a in arrays:
        a.flags.writeable = False
    return arrays


def bezier_by_arc_length(p0, p1, p2, fractions, n_dense: int = 513) -> np.ndarray:
    """Points (len(fractions), 2) of the Bézier curve at the given fractions of its arc length
    (the length from a dense polyline of ``n_dense`` points, inverted by linear interpolation).

    >>> bezier_by_arc_length((0, 0), (0.4, 0), (0.4, 0), [0.5, 1.0]).round(6).tolist()
    [[0.2, 0.0], [0.4, 0.0]]
    """
    p0, p1, p2 = (np.asarray(p, dtype=float) for p in (p0, p1, p2))
    t, a, b, c = _dense_curve(int(n_dense))
    # quadratic_bezier(p0, p1, p2, t) one coordinate at a time (contiguous arrays: faster than
    # broadcasting (n, 1) against (2,), and the same operations on every element)
    x, y = _combine((a, b, c), p0[0], p1[0], p2[0]), _combine((a, b, c), p0[1], p1[1], p2[1])
    s = np.empty(t.size)
    s[0] = 0.0
    np.cumsum(np.hypot(np.diff(x), np.diff(y)), out=s[1:])
    if s[-1] == 0.0:
        return np.repeat([[x[0], y[0]]], len(fractions), axis=0)
    t = np.interp(np.asarray(fractions, dtype=float) * s[-1], s, t)
    u = 1 - t  # quadratic_bezier at the arc-length parameters, again one coordinate at a time
    factors = (u ** 2, 2 * u * t, t ** 2)
    return np.column_stack([_combine(factors, p0[0], p1[0], p2[0]), _combine(factors, p0[1], p1[1], p2[1])])


def _combine(factors, *coordinates) -> np.ndarray:
    """Σ factor·coordinate, summed left to right as :func:`quadratic_bezier` does, leaving out the
    terms of zero coordinates (the desired path starts at 0 with its control point on the x axis):
    they only add exact zeros."""
    out = None
    for f, q in zip(factors, coordinates):
        if q != 0.0:
            out = f * q if out is None else out + f * q
    return np.zeros(factors[0].shape) if out is None else out


def check_axes(axes) -> tuple[float, float, float]:
    """(forward, backward, side) semi-axes [m], each positive."""
    if type(axes) is tuple and len(axes) == 3 and all(type(v) is float and 0.0 < v < math.inf for v in axes):
        return axes  # already checked (a generator passes its own at every frame)
    a = as_array(axes, (3,), "axes")
    if np.any(a <= 0):
        raise ValueError(f"axes must be positive (forward, backward, side) semi-axes in metres; got {a.tolist()}")
    return tuple(float(v) for v in a)


def bezier_control_points(motion_direction, axes=AXES) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(P₀, P₁, P₂) of the desired path for a motion direction (see the module docstring, step 1);
    ``axes``: the (forward, backward, side) semi-axes, default the thesis' (0.4, 0.25, 0.35) m.

    >>> [p.tolist() for p in bezier_control_points((0.0, 1.0))]
    [[0.0, 0.0], [0.016, 0.0], [0.0, 0.35]]
    """
    m = check_motion_direction(motion_direction)
    if not np.any(m):  # stop: the whole path collapses on the current position
        return np.zeros(2), np.zeros(2), np.zeros(2)
    return _control_points(m, check_axes(axes))


def _control_points(m: np.ndarray, axes: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`bezier_control_points` of a checked, non-zero motion direction and checked axes."""
    a_forward, a_backward, a_side = axes
    forward = m[0] >= 0
    p2 = np.array([(a_forward if forward else a_backward) * m[0], a_side * m[1]])
    if forward:
        p1 = np.array([min(a_forward, p2[0] + CONTROL_OFFSET), 0.0])
    else:
        p1 = np.array([max(-a_backward, p2[0] - CONTROL_OFFSET), 0.0])
    return np.zeros(2), p1, p2


def facing_angle(motion_direction, facing_direction) -> float:
    """ϑ: angle of the facing direction from the local forward axis, limited to ±π/4 when walking
    forward (m_x ≥ |m_y|) and ±π/9 otherwise; 0 for a stop request or a (0, 0) facing direction."""
    m = check_motion_direction(motion_direction)
    return _facing_angle(m, as_array(facing_direction, (2,), "facing_direction"))


def _facing_angle(m: np.ndarray, f: np.ndarray) -> float:
    """:func:`facing_angle` of a checked motion direction and a checked facing direction."""
    if (m[0] == 0.0 and m[1] == 0.0) or (f[0] == 0.0 and f[1] == 0.0):
        return 0.0
    limit = MAX_FACING_FORWARD if m[0] >= abs(m[1]) else MAX_FACING_OTHER
    return float(min(max(math.atan2(f[1], f[0]), -limit), limit))


def desired_trajectory(motion_direction, facing_direction, n_points: int = N_FUTURE,
                       horizon: float = HORIZON, axes=AXES) -> DesiredTrajectory:
    """u = {P*, D*, V*} of thesis §5.4.2 for one joystick reading (module docstring, steps 1–3);
    ``axes`` as in :func:`bezier_control_points`. Each argument is checked once (a generator calls
    this at every frame in which the stick moves)."""
    n_points = as_count(n_points, "n_points")
    horizon = as_positive(horizon, "horizon")
    m = check_motion_direction(motion_direction)
    angle = _facing_angle(m, as_array(facing_direction, (2,), "facing_direction"))
    j = np.arange(1, n_points + 1) / n_points
    axes = check_axes(axes)
    stop = bool(m[0] == 0.0 and m[1] == 0.0)
    control = (np.zeros(2),) * 3 if stop else _control_points(m, axes)
    positions = bezier_by_arc_length(*control, j)
    angles = angle * j
    directions = np.column_stack([np.cos(angles), np.sin(angles)])
    velocities = np.empty_like(positions)  # V*_j = (P*_j − P*_{j−1}) / (T/r), P*_0 = 0
    velocities[0] = positions[0] - 0.0
    np.subtract(positions[1:], positions[:-1], out=velocities[1:])
    velocities /= horizon / n_points
    return DesiredTrajectory(positions, directions, velocities, angle, stop)


def stick_readings(end_positions, end_directions, axes=AXES, still: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """The joystick readings (m, f) whose desired paths end where given futures end: the inverse of
    step 1's end point for N futures, ``end_positions`` (N, 2) [m] and ``end_directions`` (N, 2)
    in the local frame (e.g. the last point of a recorded clip's P and D: "the stick a user would
    hold to ask for this"). m = (x / a, y / a_side), a the forward or backward semi-axis of
    ``axes``, scaled back onto the ellipse when it falls outside (|m| > 1); a stop (0, 0) where the
    end point is closer than ``still`` [m]. f is the end direction (its angle is limited by
    :func:`desired_trajectory`, as for any reading).

    >>> m, f = stick_readings([[0.2, 0.0], [0.0, -0.35], [0.01, 0.0]], [[1.0, 0.0]] * 3)
    >>> m.tolist()
    [[0.5, 0.0], [0.0, -1.0], [0.0, 0.0]]
    """
    P = as_array(end_positions, ("N", 2), "end_positions")
    D = as_array(end_directions, P.shape, "end_directions")
    if np.any(np.hypot(D[:, 0], D[:, 1]) == 0.0):
        raise ValueError("end_directions must be non-zero vectors")
    a_forward, a_backward, a_side = check_axes(axes)
    still = as_positive(still, "still", allow_zero=True)
    m = np.column_stack([P[:, 0] / np.where(P[:, 0] >= 0, a_forward, a_backward), P[:, 1] / a_side])
    norm = np.hypot(m[:, 0], m[:, 1])
    m /= np.maximum(norm, 1.0)[:, None]
    m[np.hypot(P[:, 0], P[:, 1]) < still] = 0.0
    return m, D / np.hypot(D[:, 0], D[:, 1])[:, None]


def blending_weights(n_points: int, tau: float) -> np.ndarray:
    """t^τ of Eq. (5.4.3) for t equally spaced in [0, 1] (n_points values).

    >>> blending_weights(3, 2.0).tolist()
    [0.0, 0.25, 1.0]
    """
    return np.linspace(0.0, 1.0, as_count(n_points, "n_points")) ** as_positive(tau, "tau")


def blend(predicted, desired, tau: float) -> np.ndarray:
    """Ψ(a, a*, t, τ) = diag(1 − t^τ) a + diag(t^τ) a*, Eq. (5.4.3), for (r, 2) arrays: the network's
    future ``predicted`` and the user's ``desired`` (both in the local frame)."""
    a = np.asarray(predicted, dtype=float)
    if a.ndim != 2 or a.shape[1] != 2 or not np.all(np.isfinite(a)):
        raise ValueError(f"predicted must be a finite (r, 2) array; got shape {a.shape}")
    b = as_array(desired, a.shape, "desired")
    w = blending_weights(a.shape[0], tau)[:, None]
    return (1.0 - w) * a + w * b
