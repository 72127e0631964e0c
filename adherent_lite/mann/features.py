"""MANN input and output features from a retargeted trajectory (thesis §5.4.1, Eqs. 5.4.1–5.4.2).

Taught in ``book/08_mann.ipynb``.

Each sample i of a 60 Hz :class:`~adherent_lite.retarget.RetargetedTrajectory` gives

    x_i = {vec(P_i), vec(D_i), vec(V_i), l_i, s_{i-1}, ṡ_{i-1}} ∈ R^137          (Eq. 5.4.1)
    y_i = {vec(P_{i+1}), vec(D_{i+1}), vec(V_{i+1}), s_i, ṡ_i, ḃ_i} ∈ R^101      (Eq. 5.4.2)

- P: ground-projected base positions (x, y of ``root_link``) at the k = 12 window times;
- D: facing directions, the normalized ground projection of (base frontal axis + chest frontal
  axis); for iCub v2.7 the frontal axes are −x of ``root_link`` and +z of ``chest`` (§5.4.1);
- V: ground-projected base velocities, by central differences of the per-frame positions
  (``np.gradient``, the same rule as the trajectory's joint velocities);
- l_i = Σ_{j=r+1}^{k} ‖p^j − p^{j−1}‖: the length of the future part of the window (1 s);
- s, ṡ: the 32 joint positions and velocities (``robot.joint_names`` order);
- ḃ_i = β_i / Δt: the signed angle from the facing direction at t_{i−1} to the one at t_i, over Δt.

All of P, D, V are expressed in the local frame L of the sample they belong to: origin at the current
ground-projected base position, x axis along the current facing direction, y to its left. In y_i
the window is the one of sample i+1, in its own frame L_{i+1}, and only its r = 6 future points
(so y_i's P block equals the future half of x_{i+1}'s P block).

Window sample times. k = 2r = 12 points spaced Δ = 1/6 s (10 frames at 60 Hz), the current point
p^r being the 6th: t_i + (j − 6)Δ for j = 1..12, i.e. frame offsets −50, −40, ..., 0, ..., +50, +60
(−0.83 s to +1 s; the 1 s of the future is sampled at 1/6, 2/6, ..., 1 s as Eq. 5.4.2 asks). A
trajectory of N frames therefore gives N − 111 samples, for frames i = 50 .. N − 62
(:func:`feature_frames`).

vec(·) vectorizes the 2×k matrix P_i = [p^1 ... p^k] by rows (thesis): first the 12 local x, then
the 12 local y; :data:`LAYOUT` hides the order from callers.

Crouching (thesis §6.3.2). ``build_features(trajectory, head=True)`` prepends the head block H of
Eqs. (6.3.1)/(6.3.2): h = [ᴮx_hˣ, ᴵx_hᶻ] (:mod:`adherent_lite.mann.head`: the ``head`` frame's x in
the base frame of the same instant, and its height in the world) at the 12 window points in x and
at the 6 future points of the window of i+1 in y, vec'd by rows like P. Neither coordinate is
expressed in L. Inputs become 161 and outputs 113, laid out as :data:`HEAD_LAYOUT`
(``x = {H, P, D, V, l, s_prev, s_dot_prev}``, ``y = {H, P, D, V, s, s_dot, yaw_rate}``).

Where the published code of the 2021 ADHERENT paper (``ami-iit/paper_viceconte_2021_ral_adherent``,
50 Hz, 103 outputs) differs from the thesis text, this module follows the text: that code
interleaves x, y point by point; its l sums the whole window, not the future half; its yaw rate
turns the ground base direction rather than the facing direction; its velocities are backward
differences.

>>> LAYOUT.input_size, LAYOUT.output_size, HEAD_LAYOUT.input_size, HEAD_LAYOUT.output_size
(137, 101, 161, 113)
>>> LAYOUT.x["P"], LAYOUT.y["yaw_rate"]
(slice(0, 24, None), slice(100, 101, None))
>>> WINDOW_OFFSETS.tolist()
[-50, -40, -30, -20, -10, 0, 10, 20, 30, 40, 50, 60]
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from adherent_lite.checks import as_array

FPS = 60
"""Frame rate the features assume (thesis §5.2: the dataset is at 60 Hz)."""
WINDOW_STEP = 10
"""Frames between window points (1/6 s)."""
N_POINTS = 12
"""k = 2r points in the window."""
CURRENT = 5
"""0-based index of the current point p^r in the window."""
WINDOW_OFFSETS = WINDOW_STEP * (np.arange(N_POINTS) - CURRENT)
"""Frame offsets of the window points from the current frame (−50 ... +60)."""
WINDOW_TIMES = WINDOW_OFFSETS / FPS
"""Window sample times relative to t_i, seconds (−0.833 ... +1.0)."""
FUTURE = slice(CURRENT + 1, N_POINTS)
"""The r = 6 future points of a window (the ones in y)."""
BASE_FRONTAL_AXIS = np.array([-1.0, 0.0, 0.0])
"""Frontal direction of iCub v2.7's ``root_link`` in its own frame (thesis §5.4.1)."""
CHEST_FRONTAL_AXIS = np.array([0.0, 0.0, 1.0])
"""Frontal direction of iCub v2.7's ``chest`` in its own frame (thesis §5.4.1)."""
N_JOINTS = 32


def _block_slices(sizes) -> dict[str, slice]:
    out, start = {}, 0
    for name, size in sizes:
        out[name] = slice(start, start + size)
        start += size
    return out


@dataclass(frozen=True)
class FeatureLayout:
    """Where each block of Eqs. (5.4.1)/(5.4.2) lives in x (137) and y (101), and their names.

    ``x`` maps ``P, D, V, l, s_prev, s_dot_prev`` and ``y`` maps ``P, D, V, s, s_dot, yaw_rate`` to
    slices. A window block is its local x coordinates, then its local y coordinates
    (:meth:`points` turns it into (..., n, 2) points and :meth:`flatten` back). With ``head`` both
    start with the head block ``H`` of Eqs. (6.3.1)/(6.3.2) (x 161, y 113; its "points" are
    [ᴮx_hˣ, ᴵx_hᶻ]).
    """

    joint_names: tuple[str, ...] = ()
    head: bool = False
    x: dict = field(init=False)
    y: dict = field(init=False)

    def __post_init__(self):
        n_future = N_POINTS - CURRENT - 1
        x = [("P", 2 * N_POINTS), ("D", 2 * N_POINTS), ("V", 2 * N_POINTS), ("l", 1), ("s_prev", N_JOINTS),
             ("s_dot_prev", N_JOINTS)]
        y = [("P", 2 * n_future), ("D", 2 * n_future), ("V", 2 * n_future), ("s", N_JOINTS), ("s_dot", N_JOINTS),
             ("yaw_rate", 1)]
        if self.head:
            x, y = [("H", 2 * N_POINTS)] + x, [("H", 2 * n_future)] + y
        object.__setattr__(self, "x", _block_slices(x))
        object.__setattr__(self, "y", _block_slices(y))

    @property
    def input_size(self) -> int:
        return self.x["s_dot_prev"].stop

    @property
    def output_size(self) -> int:
        return self.y["yaw_rate"].stop

    @staticmethod
    def points(block) -> np.ndarray:
        """(..., 2n) window block (all x, then all y) -> (..., n, 2) points."""
        block = np.asarray(block, dtype=float)
        if block.shape[-1] % 2:
            raise ValueError(f"block must have an even last dimension; got {block.shape}")
        n = block.shape[-1] // 2
        return np.stack([block[..., :n], block[..., n:]], axis=-1)

    @staticmethod
    def flatten(points) -> np.ndarray:
        """(..., n, 2) points -> (..., 2n) window block, vec by rows of the 2×n matrix (Eq. 5.4.1)."""
        points = np.asarray(points, dtype=float)
        if points.shape[-1] != 2:
            raise ValueError(f"points must have a last dimension of 2; got {points.shape}")
        return np.concatenate([points[..., 0], points[..., 1]], axis=-1)

    def _names(self, blocks: dict, window_times) -> tuple[str, ...]:
        joints = self.joint_names or tuple(f"joint{j}" for j in range(N_JOINTS))
        names = []
        for block in blocks:
            if block in ("H", "P", "D", "V"):
                names += [f"{block}_{axis}[{t:+.3f}s]" for axis in ("xz" if block == "H" else "xy")
                          for t in window_times]
            elif block in ("l", "yaw_rate"):
                names.append(block)
            else:
                names += [f"{block}[{j}]" for j in joints]
        return tuple(names)

    @property
    def input_names(self) -> tuple[str, ...]:
        """137 (161) names such as ``P_x[-0.833s]``, ``l``, ``s_prev[l_hip_pitch]`` (``H_z[+1.000s]``)."""
        return self._names(self.x, WINDOW_TIMES)

    @property
    def output_names(self) -> tuple[str, ...]:
        """101 (113) names; window times of y are relative to t_{i+1}."""
        return self._names(self.y, WINDOW_TIMES[FUTURE])


LAYOUT = FeatureLayout()
"""The layout of the thesis features (joint names filled in by :func:`feature_layout`)."""
HEAD_LAYOUT = FeatureLayout(head=True)
"""The layout with the crouching head block, Eqs. (6.3.1)/(6.3.2): 161 inputs, 113 outputs."""


def feature_layout(robot=None, head: bool = False) -> FeatureLayout:
    """:data:`LAYOUT` (``head``: :data:`HEAD_LAYOUT`) with the robot's joint names (default iCub v2.7)."""
    from adherent_lite.robots import icub

    return FeatureLayout(joint_names=tuple((robot or icub()).joint_names), head=bool(head))


# -------------------------------------------------------------------------------------------------
# the planar pieces the generator reuses
# -------------------------------------------------------------------------------------------------


def _unit_xy(v, name: str) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(norm < 1e-9):
        raise ValueError(f"{name} must be non-zero 2-D directions")
    return v / norm


def facing_directions(base_rotations, chest_rotations) -> np.ndarray:
    """(..., 2) facing directions: normalized ground projection of ᴵR_B a_B + ᴵR_T a_T (thesis §5.4.1).

    a_B = −x (:data:`BASE_FRONTAL_AXIS`) and a_T = +z (:data:`CHEST_FRONTAL_AXIS`) for iCub v2.7.

    >>> R_B = np.diag([-1.0, -1.0, 1.0])            # root_link's -x along world +x
    >>> R_T = np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0.]])  # chest's +z along world +x
    >>> facing_directions(R_B, R_T).tolist()
    [1.0, 0.0]
    """
    frontal = np.asarray(base_rotations) @ BASE_FRONTAL_AXIS + np.asarray(chest_rotations) @ CHEST_FRONTAL_AXIS
    return _unit_xy(frontal[..., :2], "the ground projection of the base + chest frontal axes")


def chest_rotations(base_poses, joint_positions, robot=None) -> np.ndarray:
    """(N, 3, 3) world orientation ᴵR_T = ᴵR_B ᴮR_T(s) of ``chest`` by forward kinematics (Eq. 1.2.18)."""
    from adherent_lite.kinematics import Kinematics
    from adherent_lite.robots import icub

    robot = robot or icub()
    H = np.asarray(base_poses, dtype=float)
    S = np.asarray(joint_positions, dtype=float)
    kin = Kinematics.from_robot(robot)
    B_R_T = np.array([kin.update(np.eye(4), s).frame_pose("chest")[:3, :3] for s in S]).reshape(-1, 3, 3)
    return H[:, :3, :3] @ B_R_T


def planar_rotation(facing) -> np.ndarray:
    """(..., 2, 2) ᴵR_L, the rotation of the local frame L whose x axis is ``facing`` (unit 2-D)."""
    c, s = np.moveaxis(_unit_xy(facing, "facing"), -1, 0)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def to_local(points, origin, facing, vectors: bool = False) -> np.ndarray:
    """World ground points (..., n, 2) into L (origin ``origin`` (..., 2), x along ``facing``).

    ``vectors=True`` rotates only (directions, velocities): ᴸv = ᴵR_Lᵀ v; points: ᴸp = ᴵR_Lᵀ (p − o).

    >>> to_local([[1.0, 1.0]], origin=[1.0, 0.0], facing=[0.0, 1.0]).tolist()
    [[1.0, 0.0]]
    """
    points = as_array(points, (..., "n", 2), "points")
    if not vectors:
        points = points - as_array(origin, (..., 2), "origin")[..., None, :]
    return points @ planar_rotation(as_array(facing, (..., 2), "facing"))


def to_world(points, origin, facing, vectors: bool = False) -> np.ndarray:
    """Inverse of :func:`to_local`: ᴵp = o + ᴵR_L ᴸp (``vectors=True``: ᴵv = ᴵR_L ᴸv)."""
    R = planar_rotation(as_array(facing, (..., 2), "facing"))
    out = as_array(points, (..., "n", 2), "points") @ np.swapaxes(R, -1, -2)
    return out if vectors else out + as_array(origin, (..., 2), "origin")[..., None, :]


def future_length(points) -> np.ndarray:
    """l = Σ_{j=r+1}^{k} ‖p^j − p^{j−1}‖ of (..., 12, 2) window points (Eq. 5.4.1)."""
    future = np.asarray(points, dtype=float)[..., CURRENT:, :]
    return np.linalg.norm(np.diff(future, axis=-2), axis=-1).sum(-1)


def signed_angle(a, b) -> np.ndarray:
    """Signed angle (rad, in (−π, π]) turning 2-D direction ``a`` onto ``b`` (β_i of Eq. 5.4.2)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return np.arctan2(a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0], np.sum(a * b, axis=-1))


# -------------------------------------------------------------------------------------------------
# the dataset features
# -------------------------------------------------------------------------------------------------


def feature_frames(n_frames: int) -> np.ndarray:
    """Frames i of an ``n_frames`` trajectory that have a full sample (the window of i+1 included)."""
    return np.arange(-WINDOW_OFFSETS[0], n_frames - WINDOW_OFFSETS[-1] - 1)


def _check_trajectory(trajectory):
    from adherent_lite.retarget.trajectory import RetargetedTrajectory

    if not isinstance(trajectory, RetargetedTrajectory):
        raise TypeError(f"trajectory must be a RetargetedTrajectory; got {type(trajectory).__name__}")
    need = WINDOW_OFFSETS[-1] - WINDOW_OFFSETS[0] + 2
    if trajectory.n_frames < need:
        raise ValueError(f"trajectory must have at least {need} frames ({need / FPS:.2f} s at {FPS} Hz: the "
                         f"2 s feature window and the next sample's); got {trajectory.n_frames}")
    dt = np.diff(trajectory.t)
    if np.max(np.abs(dt * FPS - 1.0)) > 1e-3:
        raise ValueError(f"trajectory must be sampled uniformly at {FPS} Hz (thesis §5.2); got frame times "
                         f"{dt.min():.5f}..{dt.max():.5f} s: resample the human motion before retargeting")
    for name in ("base_poses", "joint_positions", "joint_velocities"):
        value = getattr(trajectory, name)
        if not np.all(np.isfinite(value)):
            raise ValueError(f"trajectory.{name} must be finite; found NaN or inf")
    if trajectory.joint_positions.shape[1] != N_JOINTS:
        raise ValueError(f"trajectory must have {N_JOINTS} joints; got {trajectory.joint_positions.shape[1]}")


def build_features(trajectory, robot=None, head: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """X (N−111, 137) and Y (N−111, 101), unnormalized, of Eqs. (5.4.1)/(5.4.2) (module docstring).

    ``trajectory`` is a 60 Hz :class:`~adherent_lite.retarget.RetargetedTrajectory` of N ≥ 112
    frames; ``robot`` (default iCub v2.7) gives the chest orientation. Row n is sample
    i = :func:`feature_frames` (N)[n]; the column layout is :data:`LAYOUT`. ``head=True`` adds the
    crouching head block of Eqs. (6.3.1)/(6.3.2): X (N−111, 161), Y (N−111, 113), :data:`HEAD_LAYOUT`.
    """
    if not isinstance(head, (bool, np.bool_)):
        raise TypeError(f"head must be True or False; got {head!r}")
    _check_trajectory(trajectory)
    H, S, S_dot, t = trajectory.base_poses, trajectory.joint_positions, trajectory.joint_velocities, trajectory.t
    ground = H[:, :2, 3]
    facing = facing_directions(H[:, :3, :3], chest_rotations(H, S, robot))
    velocity = np.gradient(ground, t, axis=0)
    frames = feature_frames(trajectory.n_frames)

    def window(i, which=slice(None)):
        idx = i[:, None] + WINDOW_OFFSETS[None, which]
        origin, heading = ground[i], facing[i]
        return (to_local(ground[idx], origin, heading), to_local(facing[idx], origin, heading, vectors=True),
                to_local(velocity[idx], origin, heading, vectors=True))

    P, D, V = window(frames)
    flat = FeatureLayout.flatten
    X = np.concatenate([flat(P), flat(D), flat(V), future_length(P)[:, None], S[frames - 1], S_dot[frames - 1]],
                       axis=1)
    P1, D1, V1 = window(frames + 1, FUTURE)
    yaw_rate = signed_angle(facing[frames - 1], facing[frames]) / (t[frames] - t[frames - 1])
    Y = np.concatenate([flat(P1), flat(D1), flat(V1), S[frames], S_dot[frames], yaw_rate[:, None]], axis=1)
    if head:
        from adherent_lite.mann.head import head_features

        h = head_features(trajectory, robot)
        X = np.concatenate([flat(h[frames[:, None] + WINDOW_OFFSETS]), X], axis=1)
        Y = np.concatenate([flat(h[frames[:, None] + 1 + WINDOW_OFFSETS[FUTURE]]), Y], axis=1)
    return X, Y
