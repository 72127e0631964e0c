"""The iCub v2.7 push-recovery environment of thesis §4.1 in PyBullet (gymnasium API).

Agent-environment loop (Fig. 4.1): at 25 Hz the agent sends reference velocities ``a`` for the 23
controlled joints (§4.2.1); during the next 40 ms the environment integrates them at 1 kHz into
continuous joint position references, delays the references by the episode's actuation delay, and a
joint PD (explicit torques, 1 kHz, like the physics) tracks them. Then it returns the 62-D
observation of Table 4.1 and the reward of Eq. (4.1.10) built from the 12 terms of Table 4.2.

Implementation choices (the thesis used Gazebo/DART; no code of the original environment exists):

* **Robot and world.** :class:`adherent_lite.sim.ICubSim`: the lumped iCubGazeboV2_7 (33.06 kg,
  masses, CoMs and inertias equal to pinocchio's), each foot touching the ground through its
  0.16 x 0.072 m collision box (the rectangular patch of thesis §5.3.1), the other links through
  their collision meshes (used to detect falls), a box ground re-created at every reset, sorted
  contact pairs: an episode depends only on its seed and actions.
* **Low-level control.** The well-damped joint control of :mod:`adherent_lite.sim.joint_control`
  at 1 kHz (``joint_control="damped"``): constraint-based position motors on legs and torso
  (torque-limited by the URDF efforts), explicit PD (:data:`DEFAULT_GAINS`) on the arms and on the 9
  joints the agent does not command (wrists, neck, held at 0). ``joint_control="explicit_pd"``
  restores the first version of this environment (explicit PD everywhere, whose whole-body sway
  was almost undamped: damping ratio ~0.03).
* **Actions.** ``a`` in rad/s, bounded by ±pi (±180 deg/s). Out-of-range values are **clipped**
  (Gaussian policies sample outside any box); NaN/inf or a wrong shape raise ValueError. The
  integrated references are kept inside the joint limits (their velocity is then 0) and, with
  ``reference_window`` (ours, off by default), within that many rad of the measured joints.
* **Delay.** The references reach the PD after ``d`` ms, ``d ~ U(0, 20)`` rounded to the 1 ms step.
* **Episode (§4.1.3).** Controlled joints start at N(s_bar_0, 10 deg) (clipped to the limits) with
  velocities N(0, 90 deg/s); the locked joints at 0. The base starts upright, facing +x, with its
  lowest sole corner ``initial_clearance`` above the ground. Link masses are drawn from
  N(m_i, 0.2 m_i) (clipped to >= 0.1 m_i, inertias scaled with the mass), foot friction from
  U(0.5, 3) (PyBullet multiplies it with the ground's 1.0), delay from U(0, 20) ms. Pushes of 200 N
  for 0.2 s hit the base-frame origin in uniformly random 3D directions; the time between push
  onsets is uniform in [duration, 2 * mean - duration], so it averages 5 s and pushes never overlap.
  An episode terminates when any link but the feet touches the ground (reward term -10) and is
  truncated at 150 s. Everything is configurable (:class:`PushRecoveryConfig`) and seeded through
  ``reset(seed=...)``.
* **Observation and reward** use the *nominal* pinocchio model (CoM, centroidal momentum, sole
  frames) evaluated at the simulated state, as a robot's estimator would: the randomized masses are
  the "model inaccuracies" the policy must be robust to.

>>> env = PushRecoveryEnv(pushes=False, randomize=False)
>>> obs, info = env.reset(seed=0)
>>> obs.shape, env.action_space.shape
((62,), (23,))
>>> env.close()
"""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from adherent_lite import lip
from adherent_lite.envs import rewards as rw
from adherent_lite.envs.config import (ACTION_REPEAT, AGENT_DT, DEFAULT_GAINS, MAX_JOINT_VELOCITY, POSTURAL,
                                       PushRecoveryConfig, postural_configuration)
from adherent_lite.envs.observation import N_CONTROLLED, normalize_unchecked, observation_bounds
from adherent_lite.envs.pushes import PUSH_LINKS, Push, sample_push_schedule, uniform_sphere
from adherent_lite.kinematics import Kinematics
from adherent_lite.sim import ICubSim
from adherent_lite.sim.icub_sim import SimSnapshot
from adherent_lite.sim.world import GROUND_HALF_EXTENTS, PHYSICS_DT, quiet_output

__all__ = ["PushRecoveryEnv", "PushRecoveryConfig", "Push", "sample_push_schedule", "uniform_sphere",
           "postural_configuration", "POSTURAL", "DEFAULT_GAINS", "PUSH_LINKS", "ACTION_REPEAT", "AGENT_DT",
           "PHYSICS_DT", "MAX_JOINT_VELOCITY", "GROUND_HALF_EXTENTS", "quiet_output"]


@dataclasses.dataclass(frozen=True)
class EnvSnapshot:
    """A saved instant of a :class:`PushRecoveryEnv` episode (see :meth:`PushRecoveryEnv.save_state`)."""

    sim: SimSnapshot
    s_ref: np.ndarray
    ref_history: np.ndarray
    vel_history: np.ndarray
    agent_step: int
    tau_abs: np.ndarray
    action: np.ndarray


class PushRecoveryEnv(gym.Env):
    """Balancing and push recovery of iCub v2.7 (thesis §4.1), registered as ``adherent_lite/PushRecovery-v0``.

    Keyword arguments are the fields of :class:`PushRecoveryConfig` (or pass ``config=``).
    ``reset(options=...)`` accepts ``{"pushes": [Push, ...]}`` (an explicit schedule replacing the
    random one), ``{"friction": mu}`` and ``{"delay": seconds}`` (fixed values for this episode).

    ``info`` holds ``time`` (s), ``reward_terms`` (weighted value of each Table 4.2 term, summing to
    the reward), ``reward_kernels`` (their kernel or boolean values), ``double_support``,
    ``push_active``, ``pushes_started``, ``fallen`` and the episode's ``friction``, ``delay`` and
    ``mass``. Observation (62,) and action (23,) spaces are float32 Boxes. ``env.sim`` is the
    :class:`~adherent_lite.sim.ICubSim` it runs on (read its state, add objects, render).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": int(round(1.0 / AGENT_DT))}

    EPISODE_FIELDS = frozenset({
        "episode_length", "pushes", "push_magnitude", "push_duration", "push_mean_interval", "push_link",
        "randomize", "mass_std", "friction_range", "delay_range", "friction", "delay", "joint_position_std",
        "joint_velocity_std", "initial_clearance"})
    """Config fields :meth:`configure` may change on a live environment (they are read at every reset)."""

    def __init__(self, render_mode: str | None = None, config: PushRecoveryConfig | None = None, **kwargs):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array'; got {render_mode!r}")
        if config is not None and kwargs:
            raise TypeError("pass either config= or keyword overrides, not both")
        if config is None:
            names = {f.name for f in dataclasses.fields(PushRecoveryConfig)}
            unknown = set(kwargs) - names
            if unknown:
                raise TypeError(f"unknown PushRecoveryEnv options {sorted(unknown)}; known: {sorted(names)}")
            config = PushRecoveryConfig(**kwargs)
        elif not isinstance(config, PushRecoveryConfig):
            raise TypeError(f"config must be a PushRecoveryConfig; got {type(config).__name__}")
        self.config = config
        self.render_mode = render_mode
        self.sim = ICubSim(joint_control=config.make_joint_control(), solver_iterations=config.solver_iterations,
                           render=render_mode == "rgb_array")
        self.robot = robot = self.sim.robot
        if config.push_link not in self.sim.bodies.links:
            raise ValueError(f"push_link {config.push_link!r} is not a link of the robot; "
                             f"choose an alias {sorted(PUSH_LINKS)} or one of {sorted(self.sim.bodies.links)}")
        self._kinematics = Kinematics.from_robot(robot)
        self._ctrl = robot.joint_indices("controlled")
        self._lower, self._upper = robot.lower_limits.copy(), robot.upper_limits.copy()
        self.postural = postural_configuration(robot)
        rects = [robot.sole_rectangle(f) for f in ("left", "right")]
        self._sole_centers = [np.array([0.5 * (r.x_min + r.x_max), 0.5 * (r.y_min + r.y_max), r.z, 1.0])
                              for r in rects]
        low, high = observation_bounds()
        self.observation_space = spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        self.action_space = spaces.Box(-MAX_JOINT_VELOCITY, MAX_JOINT_VELOCITY, (N_CONTROLLED,), dtype=np.float32)
        self._episode_ready = False

    def configure(self, **changes) -> PushRecoveryConfig:
        """Change episode settings (fields in :attr:`EPISODE_FIELDS`); they apply from the next ``reset()``.

        Values are validated like the constructor's. Used by training curricula through
        ``vector_env.call("configure", ...)``. Returns the new config.
        """
        fixed = set(changes) - self.EPISODE_FIELDS
        if fixed:
            known = {f.name for f in dataclasses.fields(PushRecoveryConfig)}
            what = "unknown options" if fixed - known else "options fixed at construction"
            raise ValueError(f"{what} {sorted(fixed)}; configure() changes {sorted(self.EPISODE_FIELDS)}")
        self.config = dataclasses.replace(self.config, **changes)
        return self.config

    # --- gymnasium API ----------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"pushes", "friction", "delay"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; known: ['delay', 'friction', 'pushes']")
        cfg, rng, sim, robot = self.config, self.np_random, self.sim, self.robot
        nominal = sim.bodies.nominal_mass

        # Domain randomization (§4.1.3).
        if cfg.randomize:
            scale = np.maximum(1.0 + cfg.mass_std * rng.standard_normal(nominal.shape), 0.1)
            friction = rng.uniform(*cfg.friction_range)
            delay = rng.uniform(*cfg.delay_range)
        else:
            scale, friction, delay = np.ones_like(nominal), cfg.friction, cfg.delay
        friction = float(options.get("friction", friction))
        delay = float(options.get("delay", delay))
        if not (np.isfinite(friction) and friction >= 0):
            raise ValueError(f"friction must be a finite number >= 0; got {friction}")
        if not (np.isfinite(delay) and 0 <= delay <= 1.0):
            raise ValueError(f"delay must be in [0, 1] s; got {delay}")
        sim.set_link_mass_scale(scale)
        sim.set_foot_friction(friction)
        self._friction, self._delay_steps = friction, int(round(delay / PHYSICS_DT))
        self._mass = float(nominal @ scale)

        # Initial state.
        s = self.postural.copy()
        s_dot = np.zeros(robot.n_joints)
        s[self._ctrl] += cfg.joint_position_std * rng.standard_normal(N_CONTROLLED)
        s = np.clip(s, self._lower, self._upper)
        s_dot[self._ctrl] = cfg.joint_velocity_std * rng.standard_normal(N_CONTROLLED)
        sim.reset(joint_positions=s, joint_velocities=s_dot, clearance=cfg.initial_clearance)

        # References, delay line, pushes.
        self._s_ref = s.copy()
        self._ref_history = np.repeat(s[None], self._delay_steps, axis=0)
        self._vel_history = np.zeros((self._delay_steps, robot.n_joints))
        if "pushes" in options:
            pushes = list(options["pushes"] or [])
            if not all(isinstance(x, Push) for x in pushes):
                raise TypeError("options['pushes'] must be a list of adherent_lite.envs.Push")
        elif cfg.pushes and cfg.push_magnitude > 0:
            pushes = sample_push_schedule(rng, cfg.episode_length, cfg.push_magnitude, cfg.push_duration,
                                          cfg.push_mean_interval, cfg.push_link)
        else:
            pushes = []
        for push in pushes:
            if push.link not in sim.bodies.links:
                raise ValueError(f"push link {push.link!r} is not a link of the robot; one of {sorted(sim.bodies.links)}")
        self.pushes = sorted(pushes, key=lambda x: x.start)
        for push in self.pushes:
            sim.apply_force(push.link, push.force, push.duration, start=push.start)
        self._agent_step = 0
        self._tau_abs = np.zeros(N_CONTROLLED)
        self._action = np.zeros(N_CONTROLLED)
        self._episode_ready = True
        obs, self._measurements = self._observe()
        return obs, self._info(None)

    def check_action(self, action) -> np.ndarray:
        """Validate an action: shape (23,), finite; returns it clipped to ±pi rad/s (float64)."""
        try:
            a = np.asarray(action, dtype=float)
        except (TypeError, ValueError) as err:
            raise TypeError(f"action must be a numeric array of shape ({N_CONTROLLED},); got {type(action).__name__}") from err
        if a.shape != (N_CONTROLLED,):
            raise ValueError(f"action must have shape ({N_CONTROLLED},) (reference velocities of the controlled "
                             f"joints, rad/s); got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError("action must be finite; got NaN or inf")
        return np.clip(a, -MAX_JOINT_VELOCITY, MAX_JOINT_VELOCITY)

    def step(self, action):
        if not self._episode_ready:
            raise RuntimeError("call reset() before step() (and after an episode terminates or is truncated)")
        a = self.check_action(action)
        ctrl = self._ctrl
        w = self.config.reference_window
        if w is not None:  # anti-windup (ours, see PushRecoveryConfig)
            s = self.sim.joint_state()[0][ctrl]
            self._s_ref[ctrl] = np.clip(self._s_ref[ctrl], s - w, s + w)
        # 1 kHz integration of the velocity references, kept inside the joint limits.
        ramp = np.arange(1, ACTION_REPEAT + 1)[:, None] * PHYSICS_DT
        refs = np.repeat(self._s_ref[None], ACTION_REPEAT, axis=0)
        refs[:, ctrl] = np.clip(self._s_ref[ctrl] + ramp * a, self._lower[ctrl], self._upper[ctrl])
        vels = np.diff(np.vstack([self._s_ref[None], refs]), axis=0) / PHYSICS_DT
        # Actuation delay: the joint control sees the references of d steps ago.
        d = self._delay_steps
        if d:
            all_refs, all_vels = np.vstack([self._ref_history, refs]), np.vstack([self._vel_history, vels])
            refs_cmd, vels_cmd = all_refs[:ACTION_REPEAT], all_vels[:ACTION_REPEAT]
            self._ref_history, self._vel_history = all_refs[-d:], all_vels[-d:]
        else:
            refs_cmd, vels_cmd = refs, vels
        self._s_ref = refs[-1]
        self._tau_abs = self.sim.track(refs_cmd, vels_cmd)[ctrl]  # Eq. (4.1.11)
        self._agent_step += 1
        self._action = a
        obs, m = self._observe()
        self._measurements = m
        breakdown = rw.push_recovery_reward(m, self.robot.mass, lip.GRAVITY, self.config.reward_epsilon,
                                             validate=False, torque_reading=self.config.torque_reading)
        terminated = bool(m.links_in_contact) or not self._finite
        truncated = (not terminated) and self.time >= self.config.episode_length - 1e-9
        if terminated or truncated:
            self._episode_ready = False
        return obs, breakdown.total, terminated, truncated, self._info(breakdown)

    @property
    def time(self) -> float:
        """Simulated time since reset (s)."""
        return self.sim.time

    def save_state(self) -> EnvSnapshot:
        """Save this instant of the episode (simulator and the environment's own memory).

        :meth:`restore_state` goes back to it: every future restored from it is the same for the same
        actions (and matches the run without the restore to ~1e-9, see :meth:`ICubSim.save_state`).
        Used by searches that try several futures from one state
        (:mod:`adherent_lite.envs.recovery_search`). Valid until the next ``reset()``.
        """
        if not self._episode_ready:
            raise RuntimeError("save_state() needs a running episode: call reset() first (and not after it ended)")
        return EnvSnapshot(self.sim.save_state(), self._s_ref.copy(), self._ref_history.copy(),
                           self._vel_history.copy(), self._agent_step, self._tau_abs.copy(), self._action.copy())

    def restore_state(self, snapshot: EnvSnapshot) -> np.ndarray:
        """Go back to a :meth:`save_state` instant of the current episode; returns its observation."""
        if not isinstance(snapshot, EnvSnapshot):
            raise TypeError(f"snapshot must be an EnvSnapshot from save_state(); got {type(snapshot).__name__}")
        self.sim.restore_state(snapshot.sim)
        self._s_ref, self._ref_history, self._vel_history = (
            x.copy() for x in (snapshot.s_ref, snapshot.ref_history, snapshot.vel_history))
        self._agent_step, self._tau_abs, self._action = snapshot.agent_step, snapshot.tau_abs.copy(), snapshot.action.copy()
        self._episode_ready = True
        obs, self._measurements = self._observe()
        return obs

    def discard_state(self, snapshot: EnvSnapshot) -> None:
        """Free the simulator memory of a snapshot."""
        if not isinstance(snapshot, EnvSnapshot):
            raise TypeError(f"snapshot must be an EnvSnapshot from save_state(); got {type(snapshot).__name__}")
        self.sim.discard_state(snapshot.sim)

    def _info(self, breakdown) -> dict:
        t = self.time
        info = {
            "time": t,
            "double_support": bool(self._measurements.contact_left and self._measurements.contact_right),
            "push_active": any(x.start <= t < x.end for x in self.pushes),
            "pushes_started": sum(x.start < t for x in self.pushes),
            "fallen": bool(self._measurements.links_in_contact),
            "friction": self._friction,
            "delay": self._delay_steps * PHYSICS_DT,
            "mass": self._mass,
        }
        if breakdown is not None:
            info["reward_terms"] = breakdown.weighted
            info["reward_kernels"] = breakdown.kernels
        return info

    # --- state estimation: observation and reward measurements --------------------------------------
    def state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Current ``(H_base (4, 4), s (32,), nu_mixed (38,), s_ref (32,))`` (joint order of ``robot``)."""
        return (*self.sim.state(), self._s_ref.copy())

    def _observe(self):
        H, s, nu = self.sim.state()
        kin = self._kinematics.update(H, s, nu)
        com, v_com, hg = kin.com(), kin.com_velocity(), kin.centroidal_momentum()
        soles = [kin.frame_pose(name) for name in ("l_sole", "r_sole")]

        contacts = self.sim.contacts()
        feet = (contacts.left, contacts.right)
        touching = [f.touching for f in feet]
        fz = [f.vertical_force for f in feet]
        cops = [f.normal_forces @ f.points / f.normal_forces.sum() if f.touching else np.full(3, np.nan) for f in feet]
        R = H[:3, :3]
        feet_in_base = np.stack([R.T @ (Hs[:3, 3] - H[:3, 3]) for Hs in soles])
        roll = np.arctan2(R[2, 1], R[2, 2])
        pitch = np.arcsin(np.clip(-R[2, 0], -1.0, 1.0))
        ctrl = self._ctrl
        obs = normalize_unchecked(s[ctrl], nu[6:][ctrl], H[2, 3], np.array([roll, pitch]), touching, np.array(fz),
                                  feet_in_base, v_com, self._lower[ctrl], self._upper[ctrl])
        self._finite = bool(np.all(np.isfinite(obs)))
        if not self._finite:
            obs = np.nan_to_num(obs, nan=0.0)
        support = np.concatenate([f.points[:, :2] for f in feet]).reshape(-1, 2)
        m = rw.RewardMeasurements(
            joint_torques=self._tau_abs.copy(), action=self._action.copy(), joint_positions=s[ctrl],
            postural=self.postural[ctrl], com_position=com, com_velocity=v_com,
            centroidal_momentum=hg,
            contact_left=touching[0], contact_right=touching[1], force_left=fz[0], force_right=fz[1],
            cop_left=cops[0], cop_right=cops[1],
            foot_center_left=(soles[0] @ self._sole_centers[0])[:3],
            foot_center_right=(soles[1] @ self._sole_centers[1])[:3],
            foot_up_left=float(soles[0][2, 2]), foot_up_right=float(soles[1][2, 2]),
            links_in_contact=bool(contacts.other_links), support_points=support)
        return obs.astype(np.float32), m

    @property
    def measurements(self) -> rw.RewardMeasurements:
        """The reward measurements of the latest observation (for inspection and plots)."""
        return self._measurements

    # --- rendering and cleanup ------------------------------------------------------------------------
    def render(self):
        """An RGB frame (H, W, 3) uint8 from PyBullet's TinyRenderer, camera following the base."""
        if self.render_mode != "rgb_array":
            raise RuntimeError("create the environment with render_mode='rgb_array' to render frames")
        return self.sim.render(self.config.render_width, self.config.render_height)

    def close(self):
        sim = getattr(self, "sim", None)
        if sim is not None:
            sim.close()
        super().close()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
