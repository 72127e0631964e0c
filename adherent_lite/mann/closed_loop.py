"""Closed-loop rollouts of the MANN for fine-tuning: the generator in the loop (ours).

Taught in ``book/08_mann.ipynb``; used by :func:`adherent_lite.mann.rollout.finetune_rollout`
(``adherent-lite finetune-mann --closed-loop``), whose module docstring has the open loop.

B :class:`~adherent_lite.mann.generator.TrajectoryGenerator` s are restarted at the sequences'
first frames (:meth:`~adherent_lite.mann.generator.TrajectoryGenerator.restart`) and each step's input is the one the generator builds (:meth:`~adherent_lite.mann.generator.TrajectoryGenerator.prepare`):
its own generated past path, the clip's own future path as the user's u, blended with the
network's previous prediction by Eq. (5.4.3), its joint state; the network's output then
advances the generator (:meth:`~adherent_lite.mann.generator.TrajectoryGenerator.advance`: joint
limits, yaw, feasible base of Eq. 5.3.1). The gradient flows through the joint state, as in
the open loop; the generated path is data (the feasible base is not differentiable). The
training inputs are then what the network meets in use.

Options of the closed loop, for what it left: side-stepping that drifts backward (the
chapter-8 model after four stages without them, 10 s to the left: 1.21 m sideways and 0.43 m back, where the data side-steps
1.7° back) and a slow start from rest. Driven by a side clip's own future from eight of its
frames, the generator drifts 5–25° further back than the recording over 6 s, while the same
generator fed the recorded outputs (teacher forcing) retraces the recording within 1–4°: the
drift is in the network's joints, not in the feasible base, and no joint is off on average by
more than 0.6°.

* ``joystick``: part of each batch is driven by the joystick's path for the stick that asks for
  the clip's future (:meth:`ClosedLoop.stick`) instead of the future itself. 400 updates (T = 60,
  lr 2e-5, half the batch) from the chapter-8 model: a faster start (backward 0.36 → 0.6–0.7 m in
  the first 4 s) but side-stepping swinging between checkpoints (left 18–61 cm of footstep
  displacement) and longer stops after backward walking.
* ``foot_weight``: adds the soles' placement error J (ŝ − s) [cm²] (:meth:`ClosedLoop.foot_error`),
  which weighs a joint error by how far it moves a sole relative to the base, the quantity the
  feasible base integrates. Weight 0.3 (one-step error 0.49 cm² against a z-scored MSE of 0.07),
  400 updates as above: footstep displacement forward / backward / left / right 1.5 / 2.6 / 18.5 /
  14.4 cm against 5.1 / 1.3 / 24.4 / 16.3 before, the same stops. It helps; it does not remove the
  backward drift (left walking still 0.34 m back in 10 s).

Per step (:func:`~adherent_lite.mann.evaluation.step_advance`), that drift is each side step
landing 1.6–4.1 cm behind the other foot along the facing direction (the held-out side clip:
−0.3 / −0.1 cm). Four more variants of the last stage, each from the shipped model (T = 60 unless
said, lr 2e-5, starts and stops 4×, foot weight 0.3), left / right footstep displacement [cm] at
updates 100, 200, 300, 400 of 10 s generations (shipped: 18.5 / 14.4):

* 2 s rollouts (T = 120), 300 updates: 17.0/17.6, 19.4/16.9, 16.9/12.8;
* ``foot_weight`` 1.0: 19.6/9.7, 16.5/13.9, 14.9/13.1, 17.2/10.1;
* side-stepping starts drawn 4× (``finetune-mann --side-weight 3``, :meth:`ClosedLoop.sideways`):
  18.8/20.8, 16.1/16.4, 10.2/14.5, 3.2/15.6, but left walking then travelled 0.76 and 0.21 m
  (shipped 1.28 m): it slowed down, it did not straighten;
* ``drift_weight`` (:meth:`ClosedLoop.support_motion_error`, the base displacement that the
  support sole implies, summed over the rollout; its mean square is ~4 cm² on the shipped model,
  against a foot error of ~1.9 cm²) 0.05: 17.7/11.5, 18.4/14.2, 10.5/14.4, 16.0/9.6; **0.5:
  17.4/14.8, 19.9/10.3, 13.5/12.4, 9.2/3.2**.

The figures swing by 5 cm between checkpoints of the same run; in the first three variants the
leading foot still landed 2.4–4.0 cm back per step (the model before, T = 120 at 300 updates, foot
weight 1.0 at 400, drift weight 0.05 at 300). Drift weight 0.5 at 400 updates is the **sixth
stage of the shipped chapter-8 model**: forward / backward / left / right 1.3 / 0.6 / 9.2 / 3.2 cm
(thesis 0.05 / 3.12 / 6.02 / 5.86 cm), the side steps landing −3.0 / −0.2 cm (left walk, left /
right foot) and −1.0 / +0.3 cm (right walk) along the facing direction, chapter 9's four walks
all succeeding; it side-steps more slowly (0.79 and 0.86 m in 10 s, 1.28 and 1.20 m before).
A seventh stage of the same settings (400 more updates from it, seed 1) went on trading speed for
drift: forward / backward / left / right 1.8 / 1.7 / 8.1 / 8.8, 2.7 / 2.3 / 4.4 / 7.5, 2.6 / 1.1 /
3.9 / 5.3 cm at updates 100, 200, 300, left walking 0.82, 0.54, 0.49 m in 10 s; at 400 it no longer
started to walk left (one footstep). Not shipped.
"""

from __future__ import annotations

import numpy as np
import torch

from adherent_lite.checks import as_count, as_real
from adherent_lite.mann.model import MANN


class ClosedLoop:
    """Rollouts with the generator in the loop (module docstring): ``batch_size``
    :class:`~adherent_lite.mann.generator.TrajectoryGenerator` s restarted from rows of a
    :class:`~adherent_lite.mann.dataset.MannDataset` (its clips' cached trajectories, loaded once),
    each driven by its clip's own future path (and, with the head block, the crouch button where
    the clip is crouched). ``joystick``: the fraction of each batch's sequences driven instead by
    the joystick, held at the reading that asks for the clip's future (:meth:`stick`), as a user
    would drive it: the network then learns the recorded motion from the joystick's path, whose
    shape (a Bézier, at constant speed) is not the data's. ``foot_weight``: adds that many times
    the foot-placement error of :meth:`foot_error` to the loss (0: the plain z-scored MSE)."""

    def __init__(self, model: MANN, dataset, batch_size: int, joystick: float = 0.0, foot_weight: float = 0.0,
                 drift_weight: float = 0.0):
        from adherent_lite.mann.features import HEAD_LAYOUT, LAYOUT
        from adherent_lite.mann.generator import TrajectoryGenerator
        from adherent_lite.robots import icub

        self.dataset = dataset
        self.layout = HEAD_LAYOUT if model.input_size == HEAD_LAYOUT.input_size else LAYOUT
        robot = icub()
        self.generators = [TrajectoryGenerator(model, robot=robot) for _ in range(as_count(batch_size, "batch_size"))]
        self.joystick = as_real(joystick, "joystick", low=0.0, high=1.0)
        self.foot_weight = as_real(foot_weight, "foot_weight", low=0.0)
        self.drift_weight = as_real(drift_weight, "drift_weight", low=0.0)
        self._kinematics = None
        self._trajectories = {}
        self._crouched = (dataset.crouch > 0.5 if self.layout.head and dataset.crouch is not None
                          else np.zeros(len(dataset.X), bool))  # the crouch button of each row
        self._sticks = None

    def starts(self, steps: int, split: str = "train") -> np.ndarray:
        """Rows k where a closed-loop sequence of ``steps`` frames can start: rows k … k+steps
        consecutive, the frame of row k with the 51 recorded frames before it that a restart needs."""
        from adherent_lite.mann.rollout import sequence_starts

        ds = self.dataset
        k = sequence_starts(ds.clip, ds.frame, ds.test, as_count(steps, "steps") + 1, split)
        return k[ds.frame[k] >= 51]

    def transitions(self, starts: np.ndarray, still: float = 0.05, moving: float = 0.15) -> np.ndarray:
        """The ``starts`` whose row is a start or a stop in the making: of the recorded ground speeds
        now and at the window's last point (1 s ahead), one is below ``still`` and the other above
        ``moving`` [m/s]. Repeating them in the rows drawn (``finetune-mann --transition-weight``)
        shows the network more of the rare moments when the joystick starts or stops the gait."""
        from adherent_lite.mann.features import CURRENT

        starts = np.asarray(starts, int)
        V = self._velocities(starts)
        now, ahead = np.hypot(V[:, CURRENT, 0], V[:, CURRENT, 1]), np.hypot(V[:, -1, 0], V[:, -1, 1])
        slow, fast = np.minimum(now, ahead), np.maximum(now, ahead)
        return starts[(slow < as_real(still, "still", low=0.0)) & (fast > as_real(moving, "moving", low=0.0))]

    def _velocities(self, rows: np.ndarray) -> np.ndarray:
        """(N, 12, 2) the recorded window velocities V of ``rows`` (local frame L), float64."""
        return self.layout.points(self.dataset.X[rows, self.layout.x["V"]].astype(np.float64))

    def sideways(self, starts: np.ndarray, moving: float = 0.1) -> np.ndarray:
        """The ``starts`` whose row side-steps: the recorded ground velocity now, in the local frame L,
        is faster than ``moving`` [m/s] and more lateral than longitudinal (|v_y| > |v_x|).
        Repeating them in the rows drawn (``finetune-mann --side-weight``) aims the fine-tuning at
        the side-stepping that drifts backward."""
        from adherent_lite.mann.features import CURRENT

        starts = np.asarray(starts, int)
        V = self._velocities(starts)[:, CURRENT]
        fast = np.hypot(V[:, 0], V[:, 1]) > as_real(moving, "moving", low=0.0)
        return starts[fast & (np.abs(V[:, 1]) > np.abs(V[:, 0]))]

    def _trajectory(self, clip: int):
        if clip not in self._trajectories:
            self._trajectories[clip] = self.dataset.trajectory(self.dataset.clips[clip].name)
        return self._trajectories[clip]

    def _desired(self, row: int, gen=None):
        """The clip's own future of ``row``, or with a generator the joystick's path for :meth:`stick`."""
        from adherent_lite.mann.features import CURRENT
        from adherent_lite.mann.joystick import DesiredTrajectory, desired_trajectory

        if gen is not None:
            m, f = self.stick(np.array([row]))
            return desired_trajectory(m[0], f[0], axes=gen.joystick_axes)
        x = self.dataset.X[row].astype(np.float64)
        P, D, V = (self.layout.points(x[self.layout.x[b]])[CURRENT + 1:] for b in ("P", "D", "V"))
        return DesiredTrajectory(P, D, V, 0.0, False)

    def stick(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The joystick readings (m (N, 2), f (N, 2)) that ask for the recorded future of ``rows``:
        :func:`~adherent_lite.mann.joystick.stick_readings` of its last point (1 s ahead), with the
        generators' joystick axes (computed once for the whole dataset)."""
        from adherent_lite.mann.joystick import stick_readings

        if self._sticks is None:
            X = self.dataset.X
            P, D = (self.layout.points(X[:, self.layout.x[b]].astype(np.float64))[:, -1] for b in ("P", "D"))
            self._sticks = np.hstack(stick_readings(P, D, axes=self.generators[0].joystick_axes))
        sticks = self._sticks[np.asarray(rows, int)]
        return sticks[:, :2], sticks[:, 2:]

    def foot_jacobians(self, rows: np.ndarray) -> torch.Tensor:
        """(N, 6, 32): the positions of both soles in the base frame (l_sole then r_sole, x y z)
        against the joints, at the recorded joint positions of ``rows`` (base fixed)."""
        from adherent_lite.kinematics import Kinematics

        if self._kinematics is None:
            self._kinematics = Kinematics.from_robot(self.generators[0].robot)
        kin, H = self._kinematics, np.eye(4)
        s = self.dataset.Y[np.asarray(rows, int)][:, self.layout.y["s"]].astype(np.float64)
        J = np.empty((len(s), 6, s.shape[1]))
        for k, sk in enumerate(s):
            kin.update(H, sk)
            J[k, :3], J[k, 3:] = (kin.jacobian(f)[:3, 6:] for f in ("l_sole", "r_sole"))
        return torch.from_numpy(J.astype(np.float32))

    def foot_error(self, model: MANN, pred: torch.Tensor, rows: np.ndarray, J=None) -> torch.Tensor:
        """Mean squared foot-placement error [cm²] of z-scored predictions ``pred`` (N, m) against
        the recording at ``rows``: J (ŝ − s), the soles' displacement in the base frame to first
        order (:meth:`foot_jacobians`), averaged over both soles and x, y, z. The kinematically
        feasible base moves with the stance sole, so this is what the generated base path feels
        of a joint error; the plain MSE weighs every output alike. ``J``: :meth:`foot_jacobians`
        of ``rows`` when already computed."""
        s_hat = self._joints(model, pred)
        s = torch.from_numpy(self.dataset.Y[np.asarray(rows, int)][:, self.layout.y["s"]].astype(np.float32))
        J = self.foot_jacobians(rows) if J is None else J
        e = torch.einsum("nij,nj->ni", J, s_hat - s) * 100.0
        return torch.mean(e ** 2)

    def _joints(self, model: MANN, pred: torch.Tensor) -> torch.Tensor:
        """The joint positions ŝ (N, 32) of z-scored predictions ``pred`` (N, m), in radians."""
        cols = torch.arange(model.output_size)[self.layout.y["s"]]
        return pred[:, cols] * model.y_std[cols] + model.y_mean[cols]

    def support_motion_error(self, s_hat: torch.Tensor, s_hat_prev: torch.Tensor, rows: np.ndarray,
                             prev_rows: np.ndarray, feet, J=None) -> torch.Tensor:
        """(N, 3) [cm]: how much further the support sole of each sequence (``feet``, "left"/"right",
        the generators' support feet) moves relative to the base from the previous frame with the
        generated joints (``s_hat_prev`` → ``s_hat``) than in the recording (``prev_rows`` →
        ``rows``), to first order (J of :meth:`foot_jacobians`). The feasible base moves by minus
        that motion, so its sum over a rollout is the error of the generated base displacement:
        the side-stepping drift that the per-frame :meth:`foot_error` leaves. ``J`` as there."""
        Y = self.dataset.Y
        s_cols = self.layout.y["s"]
        ds_rec = torch.from_numpy((Y[np.asarray(rows, int)][:, s_cols] - Y[np.asarray(prev_rows, int)][:, s_cols])
                                  .astype(np.float32))
        J = self.foot_jacobians(rows) if J is None else J
        pick = torch.tensor([0 if f == "left" else 3 for f in feet])[:, None] + torch.arange(3)
        J_f = torch.gather(J, 1, pick[:, :, None].expand(-1, -1, J.shape[2]))
        return torch.einsum("nij,nj->ni", J_f, (s_hat - s_hat_prev) - ds_rec) * 100.0

    def loss(self, model: MANN, rows: np.ndarray, y: torch.Tensor, feedback) -> torch.Tensor:
        """Mean z-scored MSE of the closed-loop rollouts from rows[:, 0] (B ≤ batch_size) against the
        recorded outputs y[rows[:, 1:]]: step t's input is the generator's own (its generated past,
        the clip's future of row t−1 blended with its previous prediction, its joint state, which
        carries the gradient back to the previous prediction as in :func:`rollout_loss`)."""
        ds = self.dataset
        if rows.ndim != 2 or rows.shape[1] < 2 or rows.shape[0] > len(self.generators):
            raise ValueError(f"rows must be (B <= {len(self.generators)}, T + 1 >= 2); got {rows.shape}")
        gens = self.generators[:rows.shape[0]]
        for gen, row in zip(gens, rows[:, 0]):
            gen.restart(self._trajectory(int(ds.clip[row])), int(ds.frame[row]), ds.X[row])
        crouched = self._crouched
        by_stick = np.arange(len(gens)) < round(self.joystick * len(gens))
        xc, yc, scale, offset = feedback
        total, pred = 0.0, None
        drift = 0.0
        s_prev = torch.from_numpy(ds.Y[rows[:, 0]][:, self.layout.y["s"]].astype(np.float32))  # the restart's
        for t in range(1, rows.shape[1]):
            feet = [gen.states[-1].support_foot for gen in gens]  # the foot the next advance holds
            inputs = np.array([gen.prepare(desired=self._desired(r, gen if stick else None), crouch=bool(crouched[r]))
                               for gen, r, stick in zip(gens, rows[:, t - 1], by_stick)])
            xt = model.normalize_x(inputs)
            if pred is not None:
                xt[:, xc] = pred[:, yc] * scale + offset
            pred = model(xt)
            total = total + torch.mean((pred - y[rows[:, t]]) ** 2)
            J = self.foot_jacobians(rows[:, t]) if self.foot_weight > 0 or self.drift_weight > 0 else None
            if self.foot_weight > 0:
                total = total + self.foot_weight * self.foot_error(model, pred, rows[:, t], J)
            if self.drift_weight > 0:
                s_now = self._joints(model, pred)
                drift = drift + self.support_motion_error(s_now, s_prev, rows[:, t], rows[:, t - 1], feet, J)
                s_prev = s_now
            outputs = (pred.detach() * model.y_std + model.y_mean).double().numpy()
            for gen, out in zip(gens, outputs):
                gen.advance(out)
        total = total / (rows.shape[1] - 1)
        if self.drift_weight > 0:  # the base displacement error accumulated over the rollout [cm²]
            total = total + self.drift_weight * torch.mean(drift ** 2)
        return total
