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
   (in the training features it is one frame later): the base of frame i needs s_i.
3. **Network** — blending coefficients θ_i and y_i (the normalization inside the model).
4. **Stop detection** — if ‖y_i − y_{i−1}‖ < 0.05 (z-scored outputs, so that the threshold does not
   depend on units) the base yaw rate is set to 0: no residual in-place rotation when stopped.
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
(``step(..., crouch=True)``). The input's head block H_i is
:func:`~adherent_lite.mann.crouch.head_window`: the past and current h = [ᴮx_hˣ, ᴵx_hᶻ] of the
generated frames (forward kinematics of each new frame, :mod:`adherent_lite.mann.head`), then the
network's previous head prediction blended (τ_H 1.5) with the button's constant target,
:class:`~adherent_lite.mann.crouch.HeadTargets` (default: ``model.metadata["head_targets"]``, the
averages of the training data, else the thesis' Table 6.4 values).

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

from dataclasses import dataclass

import numpy as np
import torch

from adherent_lite.checks import as_array
from adherent_lite.mann import crouch as crouch_button
from adherent_lite.mann import joystick
from adherent_lite.mann.features import CURRENT, FPS, HEAD_LAYOUT, LAYOUT, WINDOW_OFFSETS, facing_directions
from adherent_lite.mann.head import HEAD_FRAME
from adherent_lite.mann.model import MANN
from adherent_lite.retarget.base import FeasibleBase
from adherent_lite.retarget.trajectory import RetargetedTrajectory

STOP_THRESHOLD = 0.05
BASE_UPRIGHT = np.diag([-1.0, -1.0, 1.0])  # root_link's frontal −x along world +x, z up
PAST = WINDOW_OFFSETS[:CURRENT + 1]          # frame offsets −50 … 0


@dataclass(frozen=True)
class GeneratorState:
    """One generated frame: ``time`` [s], ``base_pose`` (4, 4) ᴵH_B, ``joint_positions`` and
    ``joint_velocities`` (32,) (the network's s_i, ṡ_i), ``support_foot`` / ``support_vertex`` /
    ``contact_point`` of §5.3.1, ``blending`` θ_i (K,) (NaN for the initial frame, which no prediction made), ``facing_direction`` (2,) in the world,
    ``stopped`` (the stop detection fired), ``future`` (6, 2) the blended future ground positions
    of the input, in the world frame; ``head`` (3,) the world position of the ``head`` frame and
    ``crouch`` the button (False for a model without head features)."""

    time: float
    base_pose: np.ndarray
    joint_positions: np.ndarray
    joint_velocities: np.ndarray
    support_foot: str
    support_vertex: int
    contact_point: np.ndarray
    blending: np.ndarray
    facing_direction: np.ndarray
    stopped: bool
    future: np.ndarray
    head: np.ndarray
    crouch: bool


def _rz(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class TrajectoryGenerator:
    """Autoregressive MANN generation driven by joystick directions (module docstring).

    ``model``: a trained :class:`~adherent_lite.mann.model.MANN` with the thesis sizes (137 → 101),
    or with the crouching head block (161 → 113); then ``head_targets``
    (:class:`~adherent_lite.mann.crouch.HeadTargets`) are the crouch button's targets (default: the
    model's ``metadata["head_targets"]``, else the thesis' Table 6.4 values).
    ``robot``: default iCub v2.7. ``stop_threshold``: τ_stop. ``joystick_axes``: the (forward,
    backward, side) semi-axes of the desired-path shape (§5.4.2). They set the commanded speeds and
    the thesis found its 0.4, 0.25, 0.35 m for its data; default: ``model.metadata["joystick_axes"]``
    when the model was stored with axes found for its own data, else the thesis'. :meth:`step` returns a
    :class:`GeneratorState`; :meth:`trajectory` returns all frames (the initial one at t = 0 included)
    as a 60 Hz :class:`~adherent_lite.retarget.RetargetedTrajectory` whose joint velocities are the
    network's ṡ, ``orientation_errors`` zeros (no human target) and ``metadata`` holds the
    blending coefficients, joystick inputs and stop flags.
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
        self.layout = HEAD_LAYOUT if sizes[0] == HEAD_LAYOUT.input_size else LAYOUT
        self.crouching = self.layout.head
        metadata = getattr(model, "metadata", {})
        if head_targets is None:
            stored = metadata.get("head_targets")
            head_targets = crouch_button.HeadTargets(**stored) if stored else crouch_button.THESIS_HEAD_TARGETS
        if not isinstance(head_targets, crouch_button.HeadTargets):
            raise TypeError(f"head_targets must be a HeadTargets; got {type(head_targets).__name__}")
        self.head_targets = head_targets
        self.model = model.eval()
        self.robot = robot or icub()
        self.stop_threshold = float(stop_threshold)
        if joystick_axes is None:
            joystick_axes = metadata.get("joystick_axes", joystick.AXES)
        self.joystick_axes = joystick.check_axes(joystick_axes)
        if initial_joints is None:
            stored = metadata.get("initial_joints")
            initial_joints = stored if stored is not None else model.y_mean[self.layout.y["s"]].numpy()
        s0 = as_array(initial_joints, (self.robot.n_joints,), "initial_joints")
        self._base = FeasibleBase(self.robot)
        self._chest = self.robot.check_frame("chest")
        self._head = self.robot.check_frame(HEAD_FRAME)
        self._dt = 1.0 / FPS
        # face +x exactly: undo the yaw the posture gives the facing direction
        self._yaw = 0.0
        self._yaw = -float(np.arctan2(*self._facing(BASE_UPRIGHT, s0)[::-1]))
        R = _rz(self._yaw) @ BASE_UPRIGHT
        position = self._base.start(R, s0, (0.0, 0.0))
        self._facing_now = self._facing(R, s0)
        head = self._head_position(R, position)
        self._history_xy = np.zeros((-PAST[0] + 2, 2))          # ground positions, frames −51 … 0
        self._history_dir = np.tile(self._facing_now, (-PAST[0] + 2, 1))
        self._history_head = np.tile(self._head_feature(R, position, head), (-PAST[0] + 2, 1))
        r = WINDOW_OFFSETS.size - CURRENT - 1
        self._future = (np.zeros((r, 2)), np.tile([1.0, 0.0], (r, 1)), np.zeros((r, 2)))  # at rest
        self._future_head = self._history_head[-r:].copy()
        self._joints = (s0, np.zeros_like(s0))
        self._y_prev = None
        self._weights = tuple(joystick.blending_weights(r, tau)[:, None]
                              for tau in (joystick.TAU_P, joystick.TAU_D, joystick.TAU_V))
        self._past = PAST - PAST[0] + 1
        self._u_key = self._u = None
        self.last_input = None
        self._frames, self._inputs = [], []
        self._record(0.0, R, position, s0, np.zeros_like(s0), np.full(model.n_experts, np.nan), False,
                     np.zeros((r, 2)), (0.0, 0.0), (0.0, 0.0), head, False)

    # -- kinematics ----------------------------------------------------------------------------------
    def _facing(self, R_base, s=None) -> np.ndarray:
        """World facing direction of base orientation R_base and joints s (§5.4.1); s=None reuses
        the forward kinematics the feasible base has just computed at (R_base, joints)."""
        sole = self._base.kinematics
        if s is not None:
            sole.relative_vertices(R_base, s)  # forward kinematics at s, base at the identity
        R_chest = R_base @ sole.kinematics.frame_pose(self._chest)[:3, :3]
        return facing_directions(R_base, R_chest)

    def _head_position(self, R_base, position) -> np.ndarray:
        """World position of the head frame for the base (R_base, position), reusing the forward
        kinematics of the last :meth:`_facing` or feasible-base call at these joints."""
        return position + R_base @ self._base.kinematics.kinematics.frame_pose(self._head)[:3, 3]

    @staticmethod
    def _head_feature(R_base, position, head) -> np.ndarray:
        """h = [ᴮx_hˣ, ᴵx_hᶻ] (thesis §6.3.2) of one frame."""
        return np.array([R_base[:, 0] @ (head - position), head[2]])

    # -- the loop ------------------------------------------------------------------------------------
    def _desired(self, motion_direction, facing_direction) -> joystick.DesiredTrajectory:
        """u for the joystick reading, reused while the reading does not change (a held stick)."""
        key = (motion_direction, facing_direction)
        try:
            if key == self._u_key:
                return self._u
        except (TypeError, ValueError):  # arrays compare elementwise: no reuse
            key = None
        self._u = joystick.desired_trajectory(motion_direction, facing_direction, axes=self.joystick_axes)
        self._u_key = key if isinstance(motion_direction, tuple) and isinstance(facing_direction, tuple) else None
        return self._u

    def _input(self, u: joystick.DesiredTrajectory, crouch: bool = False) -> np.ndarray:
        c, s = self._facing_now
        R = np.array([[c, -s], [s, c]])  # ᴵR_L
        w_p, w_d, w_v = self._weights
        P = np.empty((WINDOW_OFFSETS.size, 2))
        D, V = np.empty_like(P), np.empty_like(P)
        P[:CURRENT + 1] = (self._history_xy[self._past] - self._history_xy[-1]) @ R
        D[:CURRENT + 1] = self._history_dir[self._past] @ R
        xy, k = self._history_xy, self._past[:-1]
        V[:CURRENT] = (xy[k + 1] - xy[k - 1]) @ R / (2 * self._dt)  # central differences, as the features
        V[CURRENT] = (xy[-1] - xy[-2]) @ R / self._dt              # the newest frame: backward
        P[CURRENT + 1:] = (1 - w_p) * self._future[0] + w_p * u.positions  # Ψ of Eq. (5.4.3)
        d = (1 - w_d) * self._future[1] + w_d * u.directions
        D[CURRENT + 1:] = d / np.sqrt((d * d).sum(1, keepdims=True))
        V[CURRENT + 1:] = (1 - w_v) * self._future[2] + w_v * u.velocities
        step = np.diff(P[CURRENT:], axis=0)
        layout = self.layout
        x = np.empty(layout.input_size)
        for block, value in (("P", P), ("D", D), ("V", V)):
            x[layout.x[block]] = value.T.ravel()  # vec by rows: all x, then all y
        x[layout.x["l"]] = np.sqrt((step * step).sum(1)).sum()
        x[layout.x["s_prev"]], x[layout.x["s_dot_prev"]] = self._joints
        if layout.head:  # Eq. (6.3.1): the generated past h, the blended future (the crouch button)
            H = crouch_button.head_window(self._history_head[self._past], self._future_head, crouch,
                                          self.head_targets)
            x[layout.x["H"]] = layout.flatten(H)
        return x

    def step(self, motion_direction=(0.0, 0.0), facing_direction=(1.0, 0.0), desired=None,
             crouch=False) -> GeneratorState:
        """Generate the next frame for joystick directions in the local frame (x forward, y left):
        ``motion_direction`` with norm ≤ 1 ((0, 0) = stop) and ``facing_direction`` (any non-zero
        vector, its angle limited as in §5.4.2; (0, 0) = keep facing forward). ``desired``, a
        :class:`~adherent_lite.mann.joystick.DesiredTrajectory`, replaces the joystick's u (e.g. the
        future path of a recorded clip); it is blended the same way. ``crouch``: the crouch button
        (thesis §6.3.2), only for a model with the head block."""
        if desired is not None and not isinstance(desired, joystick.DesiredTrajectory):
            raise TypeError(f"desired must be a DesiredTrajectory; got {type(desired).__name__}")
        crouch = crouch_button.check_crouch(crouch)
        if crouch and not self.crouching:
            raise ValueError("crouch=True needs a MANN trained with the head features (161 inputs, "
                             "load_pretrained_mann(crouching=True)); this one has 137")
        layout = self.layout
        x = self._input(desired or self._desired(motion_direction, facing_direction), crouch)
        self.last_input = x
        model = self.model
        with torch.inference_mode():
            xn = (torch.from_numpy(x.astype(np.float32)).unsqueeze(0) - model.x_mean) / model.x_std
            theta = model.gate(xn)
            yn = model.motion(xn, theta)[0]
            y = (yn * model.y_std + model.y_mean).numpy().astype(np.float64)
        stopped = self._y_prev is not None and float(torch.linalg.vector_norm(yn - self._y_prev)) < self.stop_threshold
        self._y_prev = yn
        c, sn = self._facing_now
        future_world = layout.points(x[layout.x["P"]])[CURRENT + 1:] @ np.array([[c, sn], [-sn, c]]) \
            + self._history_xy[-1]
        s = np.clip(y[layout.y["s"]], self.robot.lower_limits, self.robot.upper_limits)
        s_dot = y[layout.y["s_dot"]]
        self._yaw += 0.0 if stopped else float(y[layout.y["yaw_rate"]][0]) * self._dt
        R = _rz(self._yaw) @ BASE_UPRIGHT
        position = self._base.step(R, s)
        facing = self._facing(R)
        head = self._head_position(R, position)
        xy = position[:2]
        self._history_xy = np.vstack([self._history_xy[1:], xy])
        self._history_dir = np.vstack([self._history_dir[1:], facing])
        points = layout.points
        self._future = (points(y[layout.y["P"]]), points(y[layout.y["D"]]), points(y[layout.y["V"]]))
        if layout.head:
            self._history_head = np.vstack([self._history_head[1:], self._head_feature(R, position, head)])
            self._future_head = points(y[layout.y["H"]])
        self._joints = (s, s_dot)
        self._facing_now = facing
        return self._record(self._frames[-1].time + self._dt, R, position, s, s_dot, theta[0].numpy().astype(float),
                            stopped, future_world, motion_direction, facing_direction, head, crouch)

    def _record(self, t, R, position, s, s_dot, theta, stopped, future, motion, facing, head, crouch) -> GeneratorState:
        H = np.eye(4)
        H[:3, :3], H[:3, 3] = R, position
        state = GeneratorState(float(t), H, s, s_dot, self._base.foot, self._base.vertex, self._base.contact.copy(),
                               theta, self._facing_now.copy(), bool(stopped), future, head, bool(crouch))
        self._frames.append(state)
        self._inputs.append((tuple(map(float, motion)), tuple(map(float, facing))))
        return state

    @property
    def states(self) -> list[GeneratorState]:
        """All generated frames so far, the initial standing one first."""
        return list(self._frames)

    def trajectory(self) -> RetargetedTrajectory:
        """Everything generated so far as a 60 Hz RetargetedTrajectory (class docstring)."""
        f = self._frames
        n = len(f)
        return RetargetedTrajectory(
            t=np.arange(n) * self._dt, base_poses=np.array([s.base_pose for s in f]),
            joint_positions=np.array([s.joint_positions for s in f]),
            joint_velocities=np.array([s.joint_velocities for s in f]),
            support_foot=np.array([s.support_foot for s in f]), support_vertex=np.array([s.support_vertex for s in f]),
            contact_points=np.array([s.contact_point for s in f]), orientation_errors=np.zeros((n, 12)),
            joint_names=self.robot.joint_names, base_method="feasible", source="MANN trajectory generator",
            metadata={"blending": np.array([s.blending for s in f]), "stopped": np.array([s.stopped for s in f]),
                      "motion_direction": np.array([m for m, _ in self._inputs]),
                      "facing_direction": np.array([d for _, d in self._inputs]),
                      "crouch": np.array([s.crouch for s in f]), "head_positions": np.array([s.head for s in f])})

