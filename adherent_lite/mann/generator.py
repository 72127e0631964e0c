"""Interactive trajectory generation with a trained MANN (thesis §5.4, Fig. 5.2, autoregressive loop).

Taught in ``book/08_mann.ipynb``.

Each :meth:`TrajectoryGenerator.step` (one 60 Hz frame) does:

1. **User input** — the joystick's motion and facing directions become u = {P*, D*, V*}
   (:func:`~adherent_lite.mann.joystick.desired_trajectory`), blended with the future part of the
   previous output y_{i−1} by Ψ of Eq. (5.4.3) (τ_P 1.5, τ_D 1.3, τ_V 1.3; blended facing
   directions are re-normalized to unit length).
2. **Input** x_i of Eq. (5.4.1) — the past half of the window (frames −50 … 0 of the generated
   motion, :data:`~adherent_lite.mann.features.WINDOW_OFFSETS`) in the current local frame L, the
   blended future half, the future length l and the joint state {s_{i−1}, ṡ_{i−1}} of the
   previous output. Past velocities are central differences of the generated ground positions, as
   in the features (the current one, with no next frame yet, a backward difference). As in the
   original implementation, the window is centred on the last generated frame, the one of s_{i−1}
   (in the training features it is one frame later: measured harmless, :mod:`~adherent_lite.mann.stopping`):
   the base of frame i needs s_i.
3. **Network** — blending coefficients θ_i and y_i (the normalization inside the model).
4. **Stop detection** (§5.4.1; ``stop_threshold`` changes τ_stop) — if ‖y_i − y_{i−1}‖ < τ_stop =
   0.05, y_i the output of Eq. (5.4.2) in its own units (m, m/s, unit vectors, rad, rad/s; why not
   z-scored: :mod:`adherent_lite.mann.stopping`), the base yaw rate is set to 0: no residual
   in-place rotation once the network has stopped (a "desired stop at the network level", which
   the thesis notes may come several frames after the stick is released).
5. **Configuration** — s_i, clipped to the joint limits (the retargeted data respects them; a
   prediction beyond them has no kinematic meaning), becomes the joint positions; the base yaw
   integrates ḃ_i (roll and
   pitch are zero, §5.4.1); the base position comes from the kinematically feasible procedure of
   §5.3.1 (:class:`~adherent_lite.retarget.base.FeasibleBase`, the same code retargeting uses),
   which also gives the support foot and contact vertex.
6. **Local frame** — the new facing direction (base −x and chest +z, forward kinematics) and
   ground position define L for the next input.

**Crouching** (thesis §6.3.2). A model with the head block (161 inputs, 113 outputs,
:data:`~adherent_lite.mann.features.HEAD_LAYOUT`) takes a third user input, the crouch button
(``step(..., crouch=True)``). The input's head block H_i is that of
:func:`~adherent_lite.mann.crouch.head_window`: the past and current h = [ᴮx_hˣ, ᴵx_hᶻ] of the
generated frames (forward kinematics of each new frame, :mod:`adherent_lite.mann.head`), then the
network's previous head prediction blended (τ_H 1.5) with the button's constant target,
:class:`~adherent_lite.mann.crouch.HeadTargets` (default: ``model.metadata["head_targets"]``, the
averages of the training data, else the thesis' Table 6.4 values).

Why a model trained one step at a time does not stop in this loop (measured) is in
:mod:`adherent_lite.mann.stopping`; :mod:`adherent_lite.mann.rollout` trains with this loop
(:meth:`restart`, :meth:`prepare`, :meth:`advance`).

**Cost of a step**: ≤ 0.5 ms on one core for the upright model (goal met; measured, and how, in
``benchmarks/bench_mann.py``).

The robot starts standing at the origin facing +x (the base yaw is chosen so that the facing
direction, which the torso posture also affects, is exactly +x), with the past window at rest and
the posture ``initial_joints`` (default: ``model.metadata["initial_joints"]`` when the training
stored one, else the mean joint posture of the training outputs).

>>> import numpy as np
>>> from adherent_lite.mann.model import MANN
>>> gen = TrajectoryGenerator(MANN(hidden=(8, 8), gating_hidden=(4, 4)))
>>> s = gen.step(motion_direction=(1.0, 0.0), facing_direction=(1.0, 0.0))
>>> round(s.time, 4), s.base_pose.shape, s.joint_positions.shape, s.support_foot in ("left", "right")
(0.0167, (4, 4), (32,), True)
"""

from __future__ import annotations

import math

import numpy as np

from adherent_lite.checks import as_array
from adherent_lite.mann import crouch as crouch_button
from adherent_lite.mann import joystick
from adherent_lite.mann.features import CURRENT, FPS, HEAD_LAYOUT, LAYOUT, N_POINTS, WINDOW_OFFSETS
from adherent_lite.mann.frames import BASE_UPRIGHT, GeneratorState, base_rotation, frames_trajectory, pose
from adherent_lite.mann.head import HEAD_FRAME
from adherent_lite.mann.model import MANN, SamplePredictor
from adherent_lite.retarget.base import FeasibleBase
from adherent_lite.retarget.trajectory import RetargetedTrajectory

STOP_THRESHOLD = 0.05
PAST = WINDOW_OFFSETS[:CURRENT + 1]          # frame offsets −50 … 0
N_HISTORY = -PAST[0] + 2                     # frames −51 … 0 kept (the oldest for a central difference)
N_FUTURE = N_POINTS - CURRENT - 1            # r = 6
class TrajectoryGenerator:
    """Autoregressive MANN generation driven by joystick directions (module docstring).

    ``model``: a trained :class:`~adherent_lite.mann.model.MANN` with the thesis sizes (137 → 101),
    or with the crouching head block (161 → 113); then ``head_targets``
    (:class:`~adherent_lite.mann.crouch.HeadTargets`) are the crouch button's targets (default: the
    model's ``metadata["head_targets"]``, else the thesis' Table 6.4 values).
    ``robot``: default iCub v2.7. ``stop_threshold``: τ_stop, on ‖y_i − y_{i−1}‖ in the units of
    Eq. (5.4.2) (module docstring). ``joystick_axes``: the (forward,
    backward, side) semi-axes of the desired-path shape (§5.4.2). They set the commanded speeds and
    the thesis found its 0.4, 0.25, 0.35 m for its data; default: ``model.metadata["joystick_axes"]``
    when the model was stored with axes found for its own data, else the thesis'. :meth:`step` returns a
    :class:`GeneratorState`; :meth:`trajectory` returns all frames (the initial one at t = 0 included)
    as a 60 Hz :class:`~adherent_lite.retarget.RetargetedTrajectory` whose joint velocities are the
    network's ṡ, ``orientation_errors`` zeros (no human target) and ``metadata`` holds the
    blending coefficients, joystick inputs and stop flags.

    The network runs through a :class:`~adherent_lite.mann.model.SamplePredictor` made at
    construction (views of the model's tensors: in-place weight updates carry over).
    """

    def __init__(self, model: MANN, robot=None, initial_joints=None, stop_threshold: float = STOP_THRESHOLD,
                 joystick_axes=None, head_targets=None):
        from adherent_lite.robots import icub

        if not isinstance(model, MANN):
            raise TypeError(f"model must be a MANN (e.g. load_pretrained_mann()); got {type(model).__name__}")
        sizes = (model.input_size, model.output_size)
        if sizes not in ((LAYOUT.input_size, LAYOUT.output_size), (HEAD_LAYOUT.input_size, HEAD_LAYOUT.output_size)):
            raise ValueError(f"model must map {LAYOUT.input_size} inputs to {LAYOUT.output_size} outputs "
                             f"(Eqs. 5.4.1/5.4.2) or, with the crouching head block, {HEAD_LAYOUT.input_size} to "
                             f"{HEAD_LAYOUT.output_size} (Eqs. 6.3.1/6.3.2); got {model.input_size} -> {model.output_size}")
        self.layout = layout = HEAD_LAYOUT if sizes[0] == HEAD_LAYOUT.input_size else LAYOUT
        self.crouching = layout.head
        metadata = getattr(model, "metadata", {})
        if head_targets is None:
            stored = metadata.get("head_targets")
            head_targets = crouch_button.HeadTargets(**stored) if stored else crouch_button.THESIS_HEAD_TARGETS
        if not isinstance(head_targets, crouch_button.HeadTargets):
            raise TypeError(f"head_targets must be a HeadTargets; got {type(head_targets).__name__}")
        self.head_targets = head_targets
        self.model = model.eval()
        self._predict = SamplePredictor(model)
        self.robot = robot or icub()
        self.stop_threshold = float(stop_threshold)
        if joystick_axes is None:
            joystick_axes = metadata.get("joystick_axes", joystick.AXES)
        self.joystick_axes = joystick.check_axes(joystick_axes)
        if initial_joints is None:
            stored = metadata.get("initial_joints")
            initial_joints = stored if stored is not None else model.y_mean[layout.y["s"]].numpy()
        s0 = as_array(initial_joints, (self.robot.n_joints,), "initial_joints")
        self._chest = self.robot.check_frame("chest")
        self._head = self.robot.check_frame(HEAD_FRAME)
        self._base = FeasibleBase(self.robot, frames=(self._chest, self._head))  # their poses from the same pass
        self._dt = 1.0 / FPS
        # face +x exactly: undo the yaw the posture gives the facing direction
        self._yaw = 0.0
        self._yaw = -float(np.arctan2(*self._facing(BASE_UPRIGHT, s0)[::-1]))
        R = base_rotation(self._yaw)
        position = self._base.start(R, s0, (0.0, 0.0))
        self._facing_now = self._facing(R, s0)
        head = self._head_position(R, position)
        # the generated past, frames −51 … 0, one row each: ground position, facing direction, head h
        # (kept up to date for a head-block model only); updated in place, the rows move up one a step
        self._history = np.zeros((N_HISTORY, 6))
        self._history[:, 2:4] = self._facing_now
        self._history[:, 4:6] = self._head_feature(R, position, head)
        # the window blocks, in their order in x and y: (H,) P, D, V; their r future points, the
        # network's last prediction, start at rest
        self._blocks = ("H", "P", "D", "V") if layout.head else ("P", "D", "V")
        nb = len(self._blocks)
        self._x_window = slice(layout.x[self._blocks[0]].start, layout.x["V"].stop)
        self._y_window = slice(layout.y[self._blocks[0]].start, layout.y["V"].stop)
        self._future = np.zeros((nb, N_FUTURE, 2))
        self._future[nb - 2, :, 0] = 1.0  # D: facing forward
        if layout.head:
            self._future[0] = self._history[-N_FUTURE:, 4:6]
        # Ψ of Eq. (5.4.3): t^τ and 1 − t^τ per block (τ_H, τ_P, τ_D, τ_V)
        taus = (crouch_button.TAU_H,) * layout.head + (joystick.TAU_P, joystick.TAU_D, joystick.TAU_V)
        self._w = np.array([joystick.blending_weights(N_FUTURE, tau)[:, None] for tau in taus])
        self._1_w = 1 - self._w
        self._head_desired = {b: crouch_button.desired_head_trajectory(b, head_targets) for b in (False, True)}
        self._joints = (s0, np.zeros_like(s0))
        self._y_prev = None
        self._past = PAST - PAST[0] + 1               # rows of frames −50, −40, …, 0 in the history
        self._k_next, self._k_prev = self._past[:-1] + 1, self._past[:-1] - 1
        self._s, self._s_dot, self._yaw_rate = layout.y["s"], layout.y["s_dot"], layout.y["yaw_rate"].start
        self._u_key = self._U = None
        self.last_input = self._pending = None
        self._frames, self._inputs = [], []
        self._record(0.0, R, position, s0, np.zeros_like(s0), np.full(model.n_experts, np.nan), False,
                     np.zeros((N_FUTURE, 2)), (0.0, 0.0), (0.0, 0.0), head, False)

    @classmethod
    def from_recording(cls, model: MANN, trajectory, frame: int, robot=None, **options) -> TrajectoryGenerator:
        """A generator whose past is a recorded 60 Hz trajectory's (e.g. a retargeted training clip)
        up to ``frame``, the last "generated" frame (:meth:`restart`). The next :meth:`step` then
        builds the input the features of that frame hold (to the current velocity, which the
        generator takes as a backward difference: tested), so rollouts can start anywhere in a clip.
        ``frame`` must have a full feature window (:func:`~adherent_lite.mann.features.feature_frames`);
        ``options`` go to the constructor."""
        from adherent_lite.mann.features import build_features, feature_frames

        gen = cls(model, robot=robot, **options)
        frames = feature_frames(trajectory.n_frames)
        frame = int(frame)
        if not frames[0] < frame <= frames[-1]:  # and a frame before the window, for its first velocity
            raise ValueError(f"frame must have a full feature window: {frames[0] + 1} … {frames[-1]} for this "
                             f"trajectory of {trajectory.n_frames} frames; got {frame}")
        X, _ = build_features(trajectory, gen.robot, head=gen.crouching)
        gen.restart(trajectory, frame, X[frame - frames[0]])
        return gen

    def restart(self, trajectory, frame: int, features_row) -> None:
        """Forget what was generated and continue from ``frame`` of a recorded trajectory instead:
        the ground positions, facing directions (and head features) of its 52 frames up to
        ``frame`` become the generated past, the joint state at ``frame`` the network's last one,
        the base its yaw and ground position (roll and pitch dropped, as the generator's), and the
        future of ``features_row`` (the features' row of ``frame``, Eq. 5.4.1 or 6.3.1) the
        network's previous future prediction. Cheaper than :meth:`from_recording` when the features
        are at hand (rollout training, :mod:`adherent_lite.mann.rollout`)."""
        from adherent_lite.mann.features import chest_rotations, facing_directions

        frame = int(frame)
        x = as_array(features_row, (self.layout.input_size,), "features_row")
        if not N_HISTORY - 1 <= frame < trajectory.n_frames:
            raise ValueError(f"frame must leave {N_HISTORY - 1} recorded frames before it: {N_HISTORY - 1} … "
                             f"{trajectory.n_frames - 1}; got {frame}")
        H, S, S_dot = trajectory.base_poses, trajectory.joint_positions, trajectory.joint_velocities
        rows = np.arange(frame - N_HISTORY + 1, frame + 1)
        facing = facing_directions(H[rows, :3, :3], chest_rotations(H[rows], S[rows], self.robot))
        M = H[frame, :3, :3] @ BASE_UPRIGHT.T
        self._yaw = float(np.arctan2(M[1, 0], M[0, 0]))
        R = base_rotation(self._yaw)
        position = self._base.start(R, S[frame], H[frame, :2, 3])
        self._history[:, :2], self._history[:, 2:4] = H[rows, :2, 3], facing
        if self.crouching:
            from adherent_lite.mann.head import head_features_of, head_positions_of

            self._history[:, 4:6] = head_features_of(H[rows], head_positions_of(H[rows], S[rows], self.robot))
        self._future = np.array([self.layout.points(x[self.layout.x[b]])[CURRENT + 1:] for b in self._blocks])
        self._facing_now = facing[-1].copy()
        self._joints = (S[frame].copy(), S_dot[frame].copy())
        self._y_prev = None
        head = self._head_position(R, position)
        self._frames, self._inputs = [], []
        self._record(0.0, R, position, S[frame].copy(), S_dot[frame].copy(), np.full(self.model.n_experts, np.nan),
                     False, np.zeros((N_FUTURE, 2)), (0.0, 0.0), (0.0, 0.0), head, False)

    # -- kinematics ----------------------------------------------------------------------------------
    def _facing(self, R_base, s=None) -> np.ndarray:
        """World facing direction of base orientation R_base and joints s (§5.4.1); s=None reuses
        the forward kinematics the feasible base has just computed at (R_base, joints).

        :func:`~adherent_lite.mann.features.facing_directions` of (ᴵR_B, ᴵR_B ᴮR_T) written out
        for iCub's axes, base −x and chest +z: the same operations on the same numbers (tested)."""
        sole = self._base.kinematics
        if s is not None:
            sole.relative_vertices(R_base, s)  # forward kinematics at s, base at the identity
        R_chest = R_base @ sole.poses[2, :3, :3]
        a, b = float(R_chest[0, 2] - R_base[0, 0]), float(R_chest[1, 2] - R_base[1, 0])
        norm = math.sqrt(a * a + b * b)
        if norm < 1e-9:
            raise ValueError("the ground projection of the base + chest frontal axes must be non-zero 2-D directions")
        return np.array([a / norm, b / norm])

    def _head_position(self, R_base, position) -> np.ndarray:
        """World position of the head frame for the base (R_base, position), reusing the forward
        kinematics of the last :meth:`_facing` or feasible-base call at these joints."""
        return position + R_base @ self._base.kinematics.poses[3, :3, 3]

    @staticmethod
    def _head_feature(R_base, position, head) -> np.ndarray:
        """h = [ᴮx_hˣ, ᴵx_hᶻ] (thesis §6.3.2) of one frame."""
        return np.array([R_base[:, 0] @ (head - position), head[2]])

    # -- the loop ------------------------------------------------------------------------------------
    def _desired(self, motion_direction, facing_direction, crouch: bool) -> tuple[np.ndarray, tuple | None]:
        """The user's future (blocks, r, 2) for the joystick reading and the button, and the reading
        as floats (None when it is not a plain pair); reused while they do not change (a held
        stick: no joystick processing at all)."""
        m, f = joystick.plain_pair(motion_direction), joystick.plain_pair(facing_direction)
        key = None if m is None or f is None else (m, f, crouch)
        if key is not None and key == self._u_key:
            return self._U, key
        u = joystick.desired_trajectory(motion_direction, facing_direction, axes=self.joystick_axes)
        self._u_key, self._U = key, self._stack(u, crouch)
        return self._U, key

    def _stack(self, u: joystick.DesiredTrajectory, crouch: bool) -> np.ndarray:
        """u (and the button's H*) as one (blocks, r, 2) array in the window's block order."""
        blocks = (u.positions, u.directions, u.velocities)
        return np.array((self._head_desired[crouch],) + blocks if self.crouching else blocks)

    def _input(self, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """x_i of Eq. (5.4.1) (Eq. 6.3.1 with the head block) for the user's future U, and the
        blended future (blocks, r, 2) that went into it."""
        c, s = self._facing_now
        R = np.array([[c, -s], [s, c]])  # ᴵR_L
        history = self._history
        past = history[self._past]          # frames −50, −40, …, 0
        xy = history[:, :2]
        # the past window of P, D, V, rotated into L in one product
        Q = np.empty((3 * (CURRENT + 1), 2))
        np.subtract(past[:, :2], xy[-1], out=Q[:CURRENT + 1])
        Q[CURRENT + 1:2 * CURRENT + 2] = past[:, 2:4]
        # central differences, as the features; the newest frame: backward
        np.subtract(xy[self._k_next], xy[self._k_prev], out=Q[2 * CURRENT + 2:-1])
        np.subtract(xy[-1], xy[-2], out=Q[-1])
        Q = Q @ R
        Q[2 * CURRENT + 2:-1] /= 2 * self._dt
        Q[-1] /= self._dt
        # the future: Ψ of Eq. (5.4.3) on every block at once, facing directions re-normalized
        B = self._1_w * self._future + self._w * U
        d = B[-2]
        B[-2] = d / np.sqrt((d * d).sum(1, keepdims=True))
        layout = self.layout
        x = np.empty(layout.input_size)
        window = x[self._x_window].reshape(len(self._blocks), 2, N_POINTS)  # [block, axis, point]: vec by rows
        window[-3:, :, :CURRENT + 1] = Q.reshape(3, CURRENT + 1, 2).transpose(0, 2, 1)
        window[:, :, CURRENT + 1:] = B.transpose(0, 2, 1)
        if layout.head:  # Eq. (6.3.1): the generated past h, the future blended with the button
            window[0, :, :CURRENT + 1] = past[:, 4:6].T
        step = np.diff(window[-3, :, CURRENT:], axis=1)  # l: the blended path from the current point on
        x[layout.x["l"]] = np.sqrt((step * step).sum(0)).sum()
        x[layout.x["s_prev"]], x[layout.x["s_dot_prev"]] = self._joints
        return x, B

    def step(self, motion_direction=(0.0, 0.0), facing_direction=(1.0, 0.0), desired=None,
             crouch=False) -> GeneratorState:
        """Generate the next frame for joystick directions in the local frame (x forward, y left):
        ``motion_direction`` with norm ≤ 1 ((0, 0) = stop) and ``facing_direction`` (any non-zero
        vector, its angle limited as in §5.4.2; (0, 0) = keep facing forward). ``desired``, a
        :class:`~adherent_lite.mann.joystick.DesiredTrajectory`, replaces the joystick's u (e.g. the
        future path of a recorded clip); it is blended the same way. ``crouch``: the crouch button
        (thesis §6.3.2), only for a model with the head block. The same as :meth:`prepare`, the
        network on its input, then :meth:`advance`."""
        x = self.prepare(motion_direction, facing_direction, desired, crouch)
        y, theta, _ = self._predict(x)
        return self.advance(y, theta)

    def prepare(self, motion_direction=(0.0, 0.0), facing_direction=(1.0, 0.0), desired=None,
                crouch=False) -> np.ndarray:
        """The first half of :meth:`step` (same arguments): the next input x_i (Eq. 5.4.1, or 6.3.1
        with the head block; also kept as ``last_input``), for a network outside the generator
        (e.g. one being trained); :meth:`advance` with its output completes the step."""
        if desired is not None and not isinstance(desired, joystick.DesiredTrajectory):
            raise TypeError(f"desired must be a DesiredTrajectory; got {type(desired).__name__}")
        crouch = crouch_button.check_crouch(crouch)
        if crouch and not self.crouching:
            raise ValueError("crouch=True needs a MANN trained with the head features (161 inputs, "
                             "load_pretrained_mann(crouching=True)); this one has 137")
        if desired is None:
            U, reading = self._desired(motion_direction, facing_direction, crouch)
        else:
            U, reading = self._stack(desired, crouch), None
        x, future = self._input(U)
        self.last_input = x
        self._pending = (future, motion_direction, facing_direction, crouch, reading)
        return x

    def advance(self, y, theta=None) -> GeneratorState:
        """The second half of :meth:`step`: the new frame from the network's output ``y`` (physical
        units, Eq. 5.4.2 or 6.3.2) for the input of the last :meth:`prepare`, and its blending
        coefficients ``theta`` (K,) (NaN when not given)."""
        if self._pending is None:
            raise RuntimeError("advance() needs an input from prepare() first")
        future, motion_direction, facing_direction, crouch, reading = self._pending
        self._pending = None
        theta = np.full(self.model.n_experts, np.nan) if theta is None else theta
        # the stop of §5.4.1: consecutive outputs of Eq. (5.4.2), in its units, almost identical
        stopped = self._y_prev is not None and math.sqrt((d := y - self._y_prev) @ d) < self.stop_threshold
        self._y_prev = y
        c, sn = self._facing_now
        future_world = future[-3] @ np.array([[c, sn], [-sn, c]]) + self._history[-1, :2]
        s = np.clip(y[self._s], self.robot.lower_limits, self.robot.upper_limits)
        s_dot = y[self._s_dot]
        self._yaw += 0.0 if stopped else float(y[self._yaw_rate]) * self._dt
        R = base_rotation(self._yaw)
        position = self._base.step(R, s)
        facing = self._facing(R)
        head = self._head_position(R, position)
        history = self._history
        history[:-1] = history[1:]
        history[-1, :2], history[-1, 2:4] = position[:2], facing
        if self.crouching:
            history[-1, 4:6] = self._head_feature(R, position, head)
        self._future = y[self._y_window].reshape(len(self._blocks), 2, N_FUTURE).transpose(0, 2, 1)
        self._joints = (s, s_dot)
        self._facing_now = facing
        return self._record(self._frames[-1].time + self._dt, R, position, s, s_dot, theta, stopped, future_world,
                            motion_direction, facing_direction, head, crouch, reading)

    def _record(self, t, R, position, s, s_dot, theta, stopped, future, motion, facing, head, crouch,
                reading=None) -> GeneratorState:
        state = GeneratorState(float(t), pose(R, position), s, s_dot, self._base.foot, self._base.vertex,
                               self._base.contact.copy(), theta, self._facing_now.copy(), bool(stopped), future, head,
                               bool(crouch))
        self._frames.append(state)
        if reading is None:
            reading = (tuple(map(float, motion)), tuple(map(float, facing)))
        self._inputs.append(reading[:2])
        return state

    @property
    def states(self) -> list[GeneratorState]:
        """All generated frames so far, the initial standing one first."""
        return list(self._frames)

    def trajectory(self) -> RetargetedTrajectory:
        """Everything generated so far as a 60 Hz RetargetedTrajectory (class docstring)."""
        return frames_trajectory(self._frames, self._inputs, self.robot.joint_names)
