"""The 62-D observation of the push-recovery environment (thesis §4.1.1, Table 4.1, Eq. 4.1.4).

Layout (in this order)::

    o_s   23  controlled joint positions   range [s_lb, s_ub]  -> 2 (s - s_lb) / (s_ub - s_lb) - 1
    o_sd  23  controlled joint velocities  range [-pi, pi]     -> s_dot / pi
    o_h    1  base height                  range [0, 0.78] m   -> 2 h / 0.78 - 1
    o_R    2  base roll, pitch             range [-2pi, 2pi]   -> angle / (2 pi)
    o_c    2  left / right foot contact    {0, 1}              -> as is
    o_f    2  left / right CoP vertical force  range [0, 330] N -> 2 f / 330 - 1
    o_F    6  left / right sole position in the base frame, norm in [0, 0.78] m -> p / 0.78
    o_v    3  CoM velocity in the mixed frame G-bar, norm in [0, 3] m/s        -> v / 3

Scalars map their Table 4.1 range linearly onto [-1, 1]; vectors whose *norm* the table normalizes
are divided by the range's upper end, so their norm maps onto [0, 1]. Values outside the table's
ranges **saturate** (scalars are clipped to [-1, 1], vectors are shortened to unit norm): the table's
ranges are the representable ones ("0.78 m represents a highly unlikely value to overcome"), and
saturation keeps every observation inside the Box returned by :func:`observation_bounds`.

>>> low, high = observation_bounds()
>>> low.shape, float(low[OBSERVATION_SLICES["contacts"]][0]), float(high.max())
((62,), 0.0, 1.0)
"""

from __future__ import annotations

import numpy as np

from adherent_lite.checks import as_array

N_CONTROLLED = 23
BASE_HEIGHT_RANGE = 0.78  # m, Table 4.1
ORIENTATION_RANGE = 2.0 * np.pi  # rad
JOINT_VELOCITY_RANGE = np.pi  # rad/s
CONTACT_FORCE_RANGE = 330.0  # N, "m g = 330 N" in §4.1.1
FEET_POSITION_RANGE = 0.78  # m
COM_VELOCITY_RANGE = 3.0  # m/s

OBSERVATION_LAYOUT: tuple[tuple[str, int, str, str], ...] = (
    ("joint_positions", N_CONTROLLED, "[s_lb, s_ub]", "rad"),
    ("joint_velocities", N_CONTROLLED, "[-pi, pi]", "rad/s"),
    ("base_height", 1, "[0, 0.78]", "m"),
    ("base_orientation", 2, "[-2pi, 2pi]", "rad"),
    ("contacts", 2, "{0, 1}", "-"),
    ("cop_forces", 2, "[0, 330]", "N"),
    ("feet_positions", 6, "norm in [0, 0.78]", "m"),
    ("com_velocity", 3, "norm in [0, 3]", "m/s"),
)
"""(name, size, Table 4.1 range, unit) of each observation block, in order (Eq. 4.1.4)."""


def _slices() -> dict[str, slice]:
    out, start = {}, 0
    for name, size, _, _ in OBSERVATION_LAYOUT:
        out[name] = slice(start, start + size)
        start += size
    return out


OBSERVATION_SLICES: dict[str, slice] = _slices()
OBSERVATION_SIZE = sum(size for _, size, _, _ in OBSERVATION_LAYOUT)
assert OBSERVATION_SIZE == 62


def observation_bounds() -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds (62,) of the normalized observation (contact flags in [0, 1])."""
    low, high = -np.ones(OBSERVATION_SIZE), np.ones(OBSERVATION_SIZE)
    low[OBSERVATION_SLICES["contacts"]] = 0.0
    return low, high


def _scale(x, lo, hi):
    return np.clip(2.0 * (np.asarray(x, dtype=float) - lo) / (hi - lo) - 1.0, -1.0, 1.0)


def _unit_ball(v, radius):
    v = np.asarray(v, dtype=float) / radius
    n = np.linalg.norm(v)
    return v / n if n > 1.0 else v


def normalize_observation(joint_positions, joint_velocities, base_height, roll_pitch, contacts,
                          cop_forces, feet_positions, com_velocity, lower_limits, upper_limits) -> np.ndarray:
    """Build the normalized 62-D observation of Eq. (4.1.4) from raw quantities (SI units).

    ``joint_positions``/``joint_velocities``/``lower_limits``/``upper_limits`` (23,) for the controlled
    joints; ``roll_pitch`` (2,) of the base; ``contacts`` (2,) booleans; ``cop_forces`` (2,) N;
    ``feet_positions`` (2, 3) left and right sole positions in the base frame; ``com_velocity`` (3,).

    >>> o = normalize_observation(np.zeros(23), np.zeros(23), 0.39, [0, 0], [1, 1], [165, 165],
    ...                           np.zeros((2, 3)), np.zeros(3), -np.ones(23), np.ones(23))
    >>> float(o[46]), o[49:53].tolist()
    (0.0, [1.0, 1.0, 0.0, 0.0])
    """
    n = N_CONTROLLED
    args = (as_array(joint_positions, (n,), "joint_positions"), as_array(joint_velocities, (n,), "joint_velocities"),
            as_array(base_height, (), "base_height"), as_array(roll_pitch, (2,), "roll_pitch"),
            as_array(contacts, (2,), "contacts"), as_array(cop_forces, (2,), "cop_forces"),
            as_array(feet_positions, (2, 3), "feet_positions"), as_array(com_velocity, (3,), "com_velocity"),
            as_array(lower_limits, (n,), "lower_limits"), as_array(upper_limits, (n,), "upper_limits"))
    if np.any(args[-1] <= args[-2]):
        raise ValueError("upper_limits must be strictly greater than lower_limits")
    return normalize_unchecked(*args)


def normalize_unchecked(s, sd, base_height, roll_pitch, contacts, cop_forces, feet, com_velocity, lo, hi) -> np.ndarray:
    """:func:`normalize_observation` without input checks (the environment's hot path)."""
    obs = np.empty(OBSERVATION_SIZE)
    sl = OBSERVATION_SLICES
    obs[sl["joint_positions"]] = _scale(s, lo, hi)
    obs[sl["joint_velocities"]] = _scale(sd, -JOINT_VELOCITY_RANGE, JOINT_VELOCITY_RANGE)
    obs[sl["base_height"]] = _scale(base_height, 0.0, BASE_HEIGHT_RANGE)
    obs[sl["base_orientation"]] = _scale(roll_pitch, -ORIENTATION_RANGE, ORIENTATION_RANGE)
    obs[sl["contacts"]] = np.asarray(contacts, dtype=float) > 0.5
    obs[sl["cop_forces"]] = _scale(cop_forces, 0.0, CONTACT_FORCE_RANGE)
    obs[sl["feet_positions"]] = np.concatenate([_unit_ball(p, FEET_POSITION_RANGE) for p in feet])
    obs[sl["com_velocity"]] = _unit_ball(com_velocity, COM_VELOCITY_RANGE)
    return obs


def observation_table() -> list[dict]:
    """Table 4.1 as computed here: name, index range, size, thesis range and unit of each block."""
    return [{"name": name, "indices": f"{OBSERVATION_SLICES[name].start}-{OBSERVATION_SLICES[name].stop - 1}",
             "size": size, "range": rng, "unit": unit} for name, size, rng, unit in OBSERVATION_LAYOUT]
