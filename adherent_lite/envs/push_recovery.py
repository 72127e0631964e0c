"""The iCub v2.7 push-recovery environment of thesis §4.1 in PyBullet (gymnasium API).

Agent-environment loop (Fig. 4.1): at 25 Hz the agent sends reference velocities ``a`` for the 23
controlled joints (§4.2.1); during the next 40 ms the environment integrates them at 1 kHz into
continuous joint position references, delays the references by the episode's actuation delay, and a
joint PD (explicit torques, 1 kHz, like the physics) tracks them. Then it returns the 62-D
observation of Table 4.1 and the reward of Eq. (4.1.10) built from the 12 terms of Table 4.2.

Implementation choices (the thesis used Gazebo/DART; no code of the original environment exists):

* **Model.** ``robot.pybullet_urdf()`` (the sanitized iCubGazeboV2_7, 33.06 kg, with its fixed
  joints lumped by :func:`adherent_lite.urdf.lump_fixed_joints` — PyBullet's own
  ``URDF_MERGE_FIXED_LINKS`` misplaces the merged links' centres of mass, by 1.6 cm for the whole
  body), loaded with ``URDF_USE_INERTIA_FROM_FILE`` (otherwise PyBullet replaces the URDF inertias
  with ones computed from the collision shapes). The 32 revolute joints, in URDF order, are mapped
  *by name* to ``robot.joint_names``; masses, CoMs and inertias equal pinocchio's (tested). Each foot
  touches the ground through its 0.16 x 0.072 m collision box (the rectangular patch of thesis
  §5.3.1, not the rounded real sole); the other links keep their collision meshes (convex hulls),
  used to detect falls. No self-collisions; no artificial link damping; the URDF's viscous joint
  damping (1 Nm s/rad) is simulated. Contact pairs are sorted (``deterministicOverlappingPairs``)
  and the ground is re-created at every reset, so an episode depends only on its seed and actions.
* **Low-level control.** Explicit PD torques ``tau = Kp (s_d - s) + Kd (s_dot_d - s_dot)`` on all 32
  joints at 1 kHz (:data:`DEFAULT_GAINS`), with the reference velocity as derivative feed-forward and
  no torque saturation ("our simulations do not saturate joint torques", §4.3.2). Explicit PD is both
  the thesis' PID and the fast option here: PyBullet's POSITION_CONTROL motors add constraint rows and
  cost 0.47 ms per step against 0.15 ms. The 9 joints that are not controlled (wrists, neck) are held
  at 0 by the same PD.
* **Actions.** ``a`` in rad/s, bounded by ±pi (±180 deg/s). Out-of-range values are **clipped**
  (Gaussian policies sample outside any box); NaN/inf or a wrong shape raise ValueError. The
  integrated references are kept inside the joint limits (their velocity is then 0).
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

import contextlib
import ctypes
import dataclasses
import os
import operator
import sys
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from adherent_lite import lip
from adherent_lite.envs import rewards as rw
from adherent_lite.envs.observation import N_CONTROLLED, _normalize, observation_bounds
from adherent_lite.robots import icub

PHYSICS_DT = 1e-3
"""Physics and PD period (s): 1 kHz (§4.1)."""
ACTION_REPEAT = 40
"""Physics steps per agent step: the agent runs at 25 Hz."""
AGENT_DT = PHYSICS_DT * ACTION_REPEAT
MAX_JOINT_VELOCITY = np.pi
"""Bound of the reference joint velocities (rad/s): 180 deg/s (§4.2.1)."""

POSTURAL = {
    "hip_pitch": 0.2283, "hip_roll": 0.0, "hip_yaw": 0.0, "knee": -0.55, "ankle_pitch": -0.3217, "ankle_roll": 0.0,
    "shoulder_pitch": -0.15, "shoulder_roll": 0.35, "shoulder_yaw": 0.0, "elbow": 0.55,
    "torso_pitch": 0.1, "torso_roll": 0.0, "torso_yaw": 0.0,
}
"""Postural reference s_bar_0 (rad) of the controlled joints, same for both sides (thesis Fig. 4.4, t_1).

The thesis shows it only as a picture. This one bends the knees by 0.55 rad; hip and ankle pitch were
solved (scipy least squares on the pinocchio model) so that, with the base upright, the soles are
flat and the CoM lies above the middle of the foot patches (tests/test_envs_push_recovery.py
checks both). Arms slightly abducted and bent, torso pitched forward by 0.1 rad.
"""

DEFAULT_GAINS = {"legs": (600.0, 3.0), "torso": (600.0, 3.0), "arms": (100.0, 1.0), "locked": (30.0, 0.3)}
"""PD gains (Kp Nm/rad, Kd Nm s/rad) per joint group: legs, torso, controlled arm joints, locked joints.

Explicit PD at 1 kHz is stable only while ``dt * lambda_max(M^-1 D) < 2``, with M the joint block of
the inverse free-floating mass matrix and D the total joint damping (Kd plus the URDF's own viscous
1 Nm s/rad, which PyBullet also applies explicitly). Over 300 random configurations of this URDF
that quantity peaks at 1.09 with these gains, 1.36 with Kd = 4 and 2.44 with Kd = 8 (where a
dangling leg indeed runs away to PyBullet's 100 rad/s clamp in the first step). The stiffness term
stays small (``dt^2 lambda_max(M^-1 Kp)`` < 0.1). Measured with these gains and zero actions: the
nominal robot stands (20 s, base drift ~1 mm, tracking error ~0.013 rad); with N(0, 2 deg) joint
noise, no pushes and no randomization, 4 of 6 seeds stand for 5 s (also with N(0, 90 deg/s) initial
joint velocities; 2 of 6 when the feet also start 2 cm above the ground). The PD alone is a weak
baseline: the thesis' full initial-state noise (10 deg, 90 deg/s) makes it fall within ~2 s.
"""

_first, _second = operator.itemgetter(0), operator.itemgetter(1)

GROUND_HALF_EXTENTS = (50.0, 50.0, 0.5)
"""Half sizes (m) of the ground box, whose top face is the plane z = 0."""

PUSH_LINKS = {"base": "root_link", "chest": "chest", "elbow": "l_elbow_1"}
"""Aliases for the links pushed in §4.3.3: base, chest and (left) elbow. Any PyBullet link name works."""


# --- small utilities ----------------------------------------------------------------------------
@contextlib.contextmanager
def quiet_output(fds=(1,)):
    """Silence C-level output on file descriptors ``fds`` (1 = stdout, 2 = stderr) for the ``with`` block.

    PyBullet prints its URDF merge log to stdout and its build banner to stderr from C, where
    ``contextlib.redirect_stdout`` cannot reach.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    saved = []
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in fds:
            try:
                saved.append((fd, os.dup(fd)))
            except OSError:  # descriptor not open: nothing to silence
                continue
            os.dup2(devnull, fd)
        yield
    finally:
        try:
            ctypes.CDLL(None).fflush(None)  # push out what C buffered while silenced
        except (OSError, AttributeError, TypeError):
            pass
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)


def _pybullet():
    if "pybullet" not in sys.modules:
        with quiet_output((1, 2)):  # the import prints "pybullet build time: ..." on stderr
            import pybullet  # noqa: F401
    return sys.modules["pybullet"]


def uniform_sphere(rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    """Unit vectors uniformly distributed on the sphere (normalized Gaussian samples).

    >>> v = uniform_sphere(np.random.default_rng(0), 4)
    >>> v.shape, bool(np.allclose(np.linalg.norm(v, axis=1), 1.0))
    ((4, 3), True)
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError("rng must be a numpy.random.Generator (e.g. np.random.default_rng(0))")
    shape = (3,) if n is None else (int(n), 3)
    while True:
        v = rng.standard_normal(shape)
        norm = np.linalg.norm(v, axis=-1, keepdims=True)
        if np.all(norm > 1e-12):
            return v / norm


@dataclass(frozen=True)
class Push:
    """An external force ``force`` (N, inertial frame) on link ``link`` from ``start`` for ``duration`` s."""

    start: float
    duration: float
    force: tuple[float, float, float]
    link: str = "root_link"

    def __post_init__(self):
        if not (np.isfinite(self.start) and self.start >= 0):
            raise ValueError(f"push start must be a finite time >= 0; got {self.start}")
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"push duration must be > 0; got {self.duration}")
        force = np.asarray(self.force, dtype=float)
        if force.shape != (3,) or not np.all(np.isfinite(force)):
            raise ValueError(f"push force must be a finite 3-vector; got {self.force!r}")
        object.__setattr__(self, "force", tuple(float(f) for f in force))
        object.__setattr__(self, "link", PUSH_LINKS.get(self.link, self.link))

    @property
    def end(self) -> float:
        return self.start + self.duration

    @property
    def magnitude(self) -> float:
        return float(np.linalg.norm(self.force))


def sample_push_schedule(rng: np.random.Generator, horizon: float, magnitude: float = 200.0,
                         duration: float = 0.2, mean_interval: float = 5.0, link: str = "root_link",
                         first_start: float = 0.0) -> list[Push]:
    """Random pushes over ``[first_start, horizon)`` (§4.1.3): spherical directions, uniform intervals.

    Onset-to-onset intervals are U(duration, 2 mean_interval - duration) (mean ``mean_interval``, no
    overlap); the first onset is ``first_start`` plus one such interval.

    >>> pushes = sample_push_schedule(np.random.default_rng(0), horizon=60.0)
    >>> 6 <= len(pushes) <= 18, pushes[0].magnitude
    (True, 200.0)
    """
    for name, value in (("horizon", horizon), ("magnitude", magnitude), ("duration", duration),
                        ("mean_interval", mean_interval), ("first_start", first_start)):
        if not np.isfinite(value) or value < 0:
            raise ValueError(f"{name} must be a finite number >= 0; got {value}")
    if duration <= 0:
        raise ValueError(f"duration must be > 0; got {duration}")
    if mean_interval < duration:
        raise ValueError(f"mean_interval ({mean_interval}) must be >= duration ({duration})")
    pushes, t = [], float(first_start)
    while True:
        t += rng.uniform(duration, 2.0 * mean_interval - duration)
        if t >= horizon:
            return pushes
        pushes.append(Push(t, duration, tuple(magnitude * uniform_sphere(rng)), link))


@dataclass
class PushRecoveryConfig:
    """All knobs of :class:`PushRecoveryEnv` (defaults: thesis §4.1.3). Times in s, angles in rad."""

    episode_length: float = 150.0
    pushes: bool = True
    push_magnitude: float = 200.0
    push_duration: float = 0.2
    push_mean_interval: float = 5.0
    push_link: str = "root_link"
    randomize: bool = True
    mass_std: float = 0.2
    friction_range: tuple[float, float] = (0.5, 3.0)
    delay_range: tuple[float, float] = (0.0, 0.020)
    friction: float = 1.0
    delay: float = 0.0
    joint_position_std: float = float(np.deg2rad(10.0))
    joint_velocity_std: float = float(np.deg2rad(90.0))
    initial_clearance: float = 0.02
    gains: dict = field(default_factory=lambda: dict(DEFAULT_GAINS))
    solver_iterations: int = 50
    reward_epsilon: float = rw.DEFAULT_EPSILON
    render_width: int = 320
    render_height: int = 240

    def __post_init__(self):
        for name in ("episode_length", "push_duration", "push_mean_interval", "render_width", "render_height",
                     "solver_iterations"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float, np.integer, np.floating)) and np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0; got {v!r}")
        for name in ("push_magnitude", "mass_std", "friction", "delay", "joint_position_std",
                     "joint_velocity_std", "initial_clearance"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float, np.integer, np.floating)) and np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0; got {v!r}")
        for name in ("friction_range", "delay_range"):
            lo, hi = (float(x) for x in getattr(self, name))
            if not (0 <= lo <= hi and np.isfinite(hi)):
                raise ValueError(f"{name} must be (low, high) with 0 <= low <= high; got {getattr(self, name)!r}")
        if max(self.delay, self.delay_range[1]) > 1.0:
            raise ValueError("delays are in seconds and must be <= 1 s")
        if self.push_mean_interval < self.push_duration:
            raise ValueError("push_mean_interval must be >= push_duration")
        if not 0 < self.reward_epsilon < 1:
            raise ValueError(f"reward_epsilon must be in (0, 1); got {self.reward_epsilon}")
        unknown = set(self.gains) - set(DEFAULT_GAINS)
        if unknown:
            raise ValueError(f"gains has unknown groups {sorted(unknown)}; expected {sorted(DEFAULT_GAINS)}")
        self.gains = {**DEFAULT_GAINS, **{k: (float(v[0]), float(v[1])) for k, v in self.gains.items()}}
        if any(kp < 0 or kd < 0 for kp, kd in self.gains.values()):
            raise ValueError(f"gains must be >= 0; got {self.gains}")
        self.push_link = PUSH_LINKS.get(self.push_link, self.push_link)


def postural_configuration(robot=None) -> np.ndarray:
    """s_bar_0 as a (32,) joint vector in ``robot.joint_names`` order (locked joints at 0)."""
    robot = robot or icub()
    s = robot.neutral_joints()
    for i in robot.joint_indices("controlled"):
        name = robot.joint_names[i]
        s[i] = POSTURAL[name.removeprefix("l_").removeprefix("r_")]
    return s


# --- the environment ------------------------------------------------------------------------------
class PushRecoveryEnv(gym.Env):
    """Balancing and push recovery of iCub v2.7 (thesis §4.1), registered as ``adherent_lite/PushRecovery-v0``.

    Keyword arguments are the fields of :class:`PushRecoveryConfig` (or pass ``config=``).
    ``reset(options=...)`` accepts ``{"pushes": [Push, ...]}`` (an explicit schedule replacing the
    random one), ``{"friction": mu}`` and ``{"delay": seconds}`` (fixed values for this episode).

    ``info`` holds ``time`` (s), ``reward_terms`` (weighted value of each Table 4.2 term, summing to
    the reward), ``reward_kernels`` (their kernel or boolean values), ``double_support``,
    ``push_active``, ``pushes_started``, ``fallen`` and the episode's ``friction``, ``delay`` and
    ``mass``. Observation (62,) and action (23,) spaces are float32 Boxes.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": int(round(1.0 / AGENT_DT))}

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
        self.robot = icub()
        robot = self.robot
        self._pin_data = robot.new_data()
        self._ctrl = robot.joint_indices("controlled")
        self._lower, self._upper = robot.lower_limits.copy(), robot.upper_limits.copy()
        self.postural = postural_configuration(robot)
        self._sole_ids = [robot.frame_id("l_sole"), robot.frame_id("r_sole")]
        rects = [robot.sole_rectangle(f) for f in ("left", "right")]
        self._sole_centers = [np.array([0.5 * (r.x_min + r.x_max), 0.5 * (r.y_min + r.y_max), r.z, 1.0])
                              for r in rects]
        self._sole_corners = [np.c_[r.corners(), np.ones(4)] for r in rects]
        kp, kd = np.zeros(robot.n_joints), np.zeros(robot.n_joints)
        groups = {"legs": robot.groups["legs"], "torso": robot.groups["torso"],
                  "arms": tuple(n for n in robot.groups["controlled"] if n in robot.groups["arms"])}
        for i, name in enumerate(robot.joint_names):
            group = next((g for g, names in groups.items() if name in names), "locked")
            kp[i], kd[i] = config.gains[group]
        self._kp, self._kd = kp, kd

        low, high = observation_bounds()
        self.observation_space = spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
        self.action_space = spaces.Box(-MAX_JOINT_VELOCITY, MAX_JOINT_VELOCITY, (N_CONTROLLED,), dtype=np.float32)

        self._p = _pybullet()
        self._client = None
        self._connect()
        self._episode_ready = False

    # --- PyBullet world ---------------------------------------------------------------------------
    def _connect(self) -> None:
        p = self._p
        self._client = cid = p.connect(p.DIRECT)
        with quiet_output((1,)):
            self._body = p.loadURDF(self.robot.pybullet_urdf(), flags=p.URDF_USE_INERTIA_FROM_FILE,
                                    physicsClientId=cid)
        # The ground is a thick box, not a GEOM_PLANE: a plane's bounding box is infinite, so every link
        # reaches the narrow phase at every step; with the box only links near the floor do (the env
        # then runs ~35% faster; contacts of the feet are the same to 1e-3 in the CoP kernel).
        self._ground_shapes = (p.createCollisionShape(p.GEOM_BOX, halfExtents=GROUND_HALF_EXTENTS,
                                                      collisionFramePosition=[0, 0, -GROUND_HALF_EXTENTS[2]],
                                                      physicsClientId=cid), -1)
        if self.render_mode == "rgb_array":
            self._ground_shapes = (self._ground_shapes[0], p.createVisualShape(
                p.GEOM_BOX, halfExtents=[5, 5, 0.0005], rgbaColor=[0.85, 0.85, 0.85, 1],
                visualFramePosition=[0, 0, -0.0005], physicsClientId=cid))
        self._ground = None
        self._new_ground()
        p.setGravity(0, 0, -lip.GRAVITY, physicsClientId=cid)
        # Sorted overlapping pairs: without them the contact order, hence round-off, depends on the
        # client's history and a reused environment drifts (~1e-5 after a few steps) from a fresh one.
        p.setPhysicsEngineParameter(fixedTimeStep=PHYSICS_DT, numSolverIterations=int(self.config.solver_iterations),
                                    deterministicOverlappingPairs=1, physicsClientId=cid)
        n = p.getNumJoints(self._body, physicsClientId=cid)
        infos = [p.getJointInfo(self._body, j, physicsClientId=cid) for j in range(n)]
        pb_names = [info[1].decode() for info in infos]
        if sorted(pb_names) != sorted(self.robot.joint_names):
            raise RuntimeError(f"PyBullet joints {pb_names} do not match the model's {self.robot.joint_names}")
        self._pb_joint = [pb_names.index(name) for name in self.robot.joint_names]
        self._links = {p.getBodyInfo(self._body, physicsClientId=cid)[0].decode(): -1}
        self._links.update({info[12].decode(): j for j, info in enumerate(infos)})
        if self.config.push_link not in self._links:
            raise ValueError(f"push_link {self.config.push_link!r} is not a link of the robot; "
                             f"choose an alias {sorted(PUSH_LINKS)} or one of {sorted(self._links)}")
        self._feet = (self._pb_joint[self.robot.joint_index("l_ankle_roll")],
                      self._pb_joint[self.robot.joint_index("r_ankle_roll")])
        dyn = [p.getDynamicsInfo(self._body, j, physicsClientId=cid) for j in range(-1, n)]
        self._nominal_mass = np.array([d[0] for d in dyn])
        self._nominal_inertia = np.array([d[2] for d in dyn])
        base_inertial = (dyn[0][3], dyn[0][4])
        self._base_inertial = base_inertial
        self._base_inertial_inv = p.invertTransform(*base_inertial)
        # Motors off: joints are driven by explicit PD torques only. No artificial air drag (PyBullet's
        # default 0.04 linear/angular damping); the URDF's viscous joint damping (1 Nm s/rad) stays.
        p.setJointMotorControlArray(self._body, list(range(n)), p.VELOCITY_CONTROL, forces=[0.0] * n,
                                    physicsClientId=cid)
        for j in range(-1, n):
            p.changeDynamics(self._body, j, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid)

    def _new_ground(self) -> None:
        """(Re)create the ground. Doing it at every reset drops the contact manifolds of the previous
        episode, so an episode depends only on its seed, not on what the client simulated before."""
        p, cid = self._p, self._client
        if self._ground is not None:
            p.removeBody(self._ground, physicsClientId=cid)
        self._ground = p.createMultiBody(0, *self._ground_shapes, physicsClientId=cid)
        p.changeDynamics(self._ground, -1, lateralFriction=1.0, physicsClientId=cid)

    def _link_origin(self, link: int) -> tuple:
        """World position of a link's URDF frame origin (PyBullet's base pose is its CoM)."""
        p, cid = self._p, self._client
        if link == -1:
            pos, orn = p.getBasePositionAndOrientation(self._body, physicsClientId=cid)
            return p.multiplyTransforms(pos, orn, *self._base_inertial_inv)[0]
        return p.getLinkState(self._body, link, physicsClientId=cid)[4]

    EPISODE_FIELDS = frozenset({
        "episode_length", "pushes", "push_magnitude", "push_duration", "push_mean_interval", "push_link",
        "randomize", "mass_std", "friction_range", "delay_range", "friction", "delay", "joint_position_std",
        "joint_velocity_std", "initial_clearance"})
    """Config fields :meth:`configure` may change on a live environment (they are read at every reset)."""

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
        cfg, rng, p, cid, robot = self.config, self.np_random, self._p, self._client, self.robot
        self._new_ground()

        # Domain randomization (§4.1.3).
        if cfg.randomize:
            scale = np.maximum(1.0 + cfg.mass_std * rng.standard_normal(self._nominal_mass.shape), 0.1)
            friction = rng.uniform(*cfg.friction_range)
            delay = rng.uniform(*cfg.delay_range)
        else:
            scale, friction, delay = np.ones_like(self._nominal_mass), cfg.friction, cfg.delay
        friction = float(options.get("friction", friction))
        delay = float(options.get("delay", delay))
        if not (np.isfinite(friction) and friction >= 0):
            raise ValueError(f"friction must be a finite number >= 0; got {friction}")
        if not (np.isfinite(delay) and 0 <= delay <= 1.0):
            raise ValueError(f"delay must be in [0, 1] s; got {delay}")
        for k, j in enumerate(range(-1, len(self._nominal_mass) - 1)):
            p.changeDynamics(self._body, j, mass=float(self._nominal_mass[k] * scale[k]),
                             localInertiaDiagonal=list(self._nominal_inertia[k] * scale[k]), physicsClientId=cid)
        for foot in self._feet:
            p.changeDynamics(self._body, foot, lateralFriction=friction, physicsClientId=cid)
        self._friction, self._delay_steps = friction, int(round(delay / PHYSICS_DT))
        self._mass = float(self._nominal_mass @ scale)

        # Initial state.
        s = self.postural.copy()
        s_dot = np.zeros(robot.n_joints)
        s[self._ctrl] += cfg.joint_position_std * rng.standard_normal(N_CONTROLLED)
        s = np.clip(s, self._lower, self._upper)
        s_dot[self._ctrl] = cfg.joint_velocity_std * rng.standard_normal(N_CONTROLLED)
        H = np.eye(4)
        H[:2, :2] = [[-1.0, 0.0], [0.0, -1.0]]  # root_link x points backwards: yaw pi faces +x
        H[2, 3] = cfg.initial_clearance - self._lowest_sole_point(H, s)
        quat = (0.0, 0.0, 1.0, 0.0)  # yaw pi
        p.resetBasePositionAndOrientation(self._body, *p.multiplyTransforms(H[:3, 3], quat, *self._base_inertial),
                                          physicsClientId=cid)
        p.resetBaseVelocity(self._body, [0, 0, 0], [0, 0, 0], physicsClientId=cid)
        for i, j in enumerate(self._pb_joint):
            p.resetJointState(self._body, j, s[i], s_dot[i], physicsClientId=cid)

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
            if push.link not in self._links:
                raise ValueError(f"push link {push.link!r} is not a link of the robot; one of {sorted(self._links)}")
        self.pushes = sorted(pushes, key=lambda x: x.start)
        self._push_steps = [(int(round(x.start / PHYSICS_DT)), int(round(x.end / PHYSICS_DT)),
                             self._links[x.link], x.force) for x in self.pushes]
        self._physics_step = 0
        self._agent_step = 0
        self._tau_abs = np.zeros(N_CONTROLLED)
        self._action = np.zeros(N_CONTROLLED)
        self._episode_ready = True
        obs, self._measurements = self._observe()
        return obs, self._info(None)

    def _lowest_sole_point(self, H_base, s) -> float:
        import pinocchio as pin

        model, data = self.robot.model, self._pin_data
        pin.framesForwardKinematics(model, data, self.robot.q_pin(H_base, s))
        return min(float((data.oMf[fid].homogeneous @ corners.T)[2].min())
                   for fid, corners in zip(self._sole_ids, self._sole_corners))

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
        p, cid, body = self._p, self._client, self._body
        n = self.robot.n_joints
        # 1 kHz integration of the velocity references, kept inside the joint limits.
        ramp = np.arange(1, ACTION_REPEAT + 1)[:, None] * PHYSICS_DT
        refs = np.repeat(self._s_ref[None], ACTION_REPEAT, axis=0)
        refs[:, self._ctrl] = np.clip(self._s_ref[self._ctrl] + ramp * a, self._lower[self._ctrl], self._upper[self._ctrl])
        vels = np.diff(np.vstack([self._s_ref[None], refs]), axis=0) / PHYSICS_DT
        # Actuation delay: the PD sees the references of d steps ago.
        d = self._delay_steps
        if d:
            all_refs, all_vels = np.vstack([self._ref_history, refs]), np.vstack([self._vel_history, vels])
            refs_cmd, vels_cmd = all_refs[:ACTION_REPEAT], all_vels[:ACTION_REPEAT]
            self._ref_history, self._vel_history = all_refs[-d:], all_vels[-d:]
        else:
            refs_cmd, vels_cmd = refs, vels
        self._s_ref = refs[-1]
        pb_joint, ctrl, kp, kd = self._pb_joint, self._ctrl, self._kp, self._kd
        torque_mode, get_states, set_motors, step_sim = (p.TORQUE_CONTROL, p.getJointStates,
                                                          p.setJointMotorControlArray, p.stepSimulation)
        tau_abs = np.zeros(n)
        k0 = self._physics_step
        pushes = [x for x in self._push_steps if x[0] < k0 + ACTION_REPEAT and x[1] > k0]
        for i in range(ACTION_REPEAT):
            for start, end, link, force in pushes:
                if start <= k0 + i < end:
                    p.applyExternalForce(body, link, force, self._link_origin(link), p.WORLD_FRAME,
                                         physicsClientId=cid)
            states = get_states(body, pb_joint, physicsClientId=cid)
            q = np.fromiter(map(_first, states), float, n)
            v = np.fromiter(map(_second, states), float, n)
            tau = kp * (refs_cmd[i] - q) + kd * (vels_cmd[i] - v)
            set_motors(body, pb_joint, torque_mode, forces=tau, physicsClientId=cid)
            step_sim(physicsClientId=cid)
            tau_abs += np.abs(tau)
        self._physics_step += ACTION_REPEAT
        self._agent_step += 1
        self._tau_abs = tau_abs[ctrl] / ACTION_REPEAT  # Eq. (4.1.11)
        self._action = a
        obs, m = self._observe()
        self._measurements = m
        breakdown = rw.push_recovery_reward(m, self.robot.mass, lip.GRAVITY, self.config.reward_epsilon,
                                             validate=False)
        terminated = bool(m.links_in_contact) or not self._finite
        truncated = (not terminated) and self.time >= self.config.episode_length - 1e-9
        if terminated or truncated:
            self._episode_ready = False
        return obs, breakdown.total, terminated, truncated, self._info(breakdown)

    @property
    def time(self) -> float:
        """Simulated time since reset (s)."""
        return self._physics_step * PHYSICS_DT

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
        p, cid, body = self._p, self._client, self._body
        pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=cid)
        lin, ang = p.getBaseVelocity(body, physicsClientId=cid)
        origin, quat = p.multiplyTransforms(pos, orn, *self._base_inertial_inv)
        H = np.eye(4)
        H[:3, :3] = np.reshape(p.getMatrixFromQuaternion(quat), (3, 3))
        H[:3, 3] = origin
        omega = np.asarray(ang)
        v_origin = np.asarray(lin) + np.cross(omega, H[:3, 3] - np.asarray(pos))
        states = p.getJointStates(body, self._pb_joint, physicsClientId=cid)
        s = np.array([x[0] for x in states])
        s_dot = np.array([x[1] for x in states])
        return H, s, np.concatenate([v_origin, omega, s_dot]), self._s_ref.copy()

    def _observe(self):
        import pinocchio as pin

        p, cid = self._p, self._client
        robot, model, data = self.robot, self.robot.model, self._pin_data
        H, s, nu, _ = self.state()
        q = np.concatenate([H[:3, 3], pin.Quaternion(H[:3, :3]).coeffs(), s])
        hg = pin.computeCentroidalMomentum(model, data, q, robot.v_pin(nu, H))
        com, v_com = data.com[0].copy(), data.vcom[0].copy()
        soles = []
        for fid in self._sole_ids:
            pin.updateFramePlacement(model, data, fid)
            soles.append(data.oMf[fid].homogeneous.copy())

        contacts = p.getContactPoints(self._body, self._ground, physicsClientId=cid)
        foot_points = ([], [])
        foot_forces = ([], [])
        links_touch = False
        for c in contacts:
            link, fn = c[3], c[9]
            if link in self._feet:
                if fn > 0.0:
                    k = self._feet.index(link)
                    foot_points[k].append(c[6])
                    foot_forces[k].append(fn * c[7][2])
            elif fn > 0.0 or c[8] < 0.0:
                links_touch = True
        touching = [len(f) > 0 for f in foot_forces]
        fz = [float(np.sum(f)) for f in foot_forces]
        cops = [np.asarray(pts).T @ np.asarray(f) / np.sum(f) if t else np.full(3, np.nan)
                for pts, f, t in zip(foot_points, foot_forces, touching)]
        R = H[:3, :3]
        feet_in_base = np.stack([R.T @ (Hs[:3, 3] - H[:3, 3]) for Hs in soles])
        roll = np.arctan2(R[2, 1], R[2, 2])
        pitch = np.arcsin(np.clip(-R[2, 0], -1.0, 1.0))
        ctrl = self._ctrl
        obs = _normalize(s[ctrl], nu[6:][ctrl], H[2, 3], np.array([roll, pitch]), touching, np.array(fz),
                         feet_in_base, v_com, self._lower[ctrl], self._upper[ctrl])
        self._finite = bool(np.all(np.isfinite(obs)))
        if not self._finite:
            obs = np.nan_to_num(obs, nan=0.0)
        support = np.array([pt[:2] for pts in foot_points for pt in pts]).reshape(-1, 2)
        m = rw.RewardMeasurements(
            joint_torques=self._tau_abs.copy(), action=self._action.copy(), joint_positions=s[ctrl],
            postural=self.postural[ctrl], com_position=com, com_velocity=v_com,
            centroidal_momentum=np.concatenate([hg.linear, hg.angular]),
            contact_left=touching[0], contact_right=touching[1], force_left=fz[0], force_right=fz[1],
            cop_left=cops[0], cop_right=cops[1],
            foot_center_left=(soles[0] @ self._sole_centers[0])[:3],
            foot_center_right=(soles[1] @ self._sole_centers[1])[:3],
            foot_up_left=float(soles[0][2, 2]), foot_up_right=float(soles[1][2, 2]),
            links_in_contact=links_touch, support_points=support)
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
        p, cid, cfg = self._p, self._client, self.config
        target = self._link_origin(-1)
        view = p.computeViewMatrixFromYawPitchRoll(target, 2.0, 50.0, -15.0, 0.0, 2, physicsClientId=cid)
        proj = p.computeProjectionMatrixFOV(50.0, cfg.render_width / cfg.render_height, 0.05, 20.0, physicsClientId=cid)
        _, _, rgba, _, _ = p.getCameraImage(cfg.render_width, cfg.render_height, view, proj,
                                            renderer=p.ER_TINY_RENDERER, physicsClientId=cid)
        return np.reshape(np.asarray(rgba, dtype=np.uint8), (cfg.render_height, cfg.render_width, 4))[:, :, :3].copy()

    def close(self):
        if self._client is not None:
            try:
                self._p.disconnect(physicsClientId=self._client)
            except Exception:  # already disconnected (e.g. interpreter shutdown)
                pass
            self._client = None
        super().close()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
