"""``ICubSim``: the simulated iCub v2.7 that every PyBullet chapter uses (taught in book/06_push_recovery.ipynb).

One object owns one PyBullet client with the robot on a flat ground (:mod:`adherent_lite.sim.world`),
tracks joint references at 1 kHz with well-damped joint control (:mod:`adherent_lite.sim.joint_control`),
applies external forces on named links, and measures what a robot's estimator would: base pose and
mixed twist (thesis Eq. 1.2.16), joint state and torques, per-foot contact wrenches and CoPs, the
ZMP and which links touch the ground (:mod:`adherent_lite.sim.contacts`).

>>> from adherent_lite.sim import postural_configuration
>>> sim = ICubSim()
>>> s0 = postural_configuration(sim.robot)
>>> sim.reset(joint_positions=s0)
>>> sim.set_joint_references(s0)
>>> sim.step(200)
>>> round(sim.time, 3), sorted(sim.links_touching_ground())
(0.2, [])
>>> sim.close()
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adherent_lite.checks import as_array, as_count, as_positive
from adherent_lite.rigid import as_transform
from adherent_lite.robots import icub
from adherent_lite.sim import contacts as ct
from adherent_lite.sim.joint_control import JointControl, JointController
from adherent_lite.sim.world import PHYSICS_DT, connect, ground_shapes, load_pybullet, load_robot

UPRIGHT_FACING_X = np.array([[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]])
"""Base orientation of the upright robot facing +x: iCub's ``root_link`` x axis points backwards."""


@dataclass(frozen=True)
class _Force:
    link: int
    force: tuple
    start: int
    end: int


@dataclass(frozen=True)
class SimSnapshot:
    """A saved instant of one :class:`ICubSim` episode (see :meth:`ICubSim.save_state`)."""

    state_id: int
    owner: int  # id() of the ICubSim that saved it
    episode: int
    physics_step: int
    references: tuple  # (s_ref, s_dot_ref)
    forces: tuple
    controller: tuple


class ICubSim:
    """The nominal iCub v2.7 on a flat ground in PyBullet, stepped at 1 kHz.

    ``joint_control`` (default :class:`JointControl`: motors on legs and torso); ``solver_iterations``
    of PyBullet's constraint solver (10: standing, falling and the sway response are the same as with
    50, measured in tests/test_sim.py); ``render=True`` adds a visual ground for :meth:`render`.
    Joint vectors are (32,) in ``robot.joint_names`` order.
    """

    def __init__(self, joint_control: JointControl | None = None, solver_iterations: int = 10,
                 render: bool = False, robot=None):
        self.robot = robot or icub()
        self.joint_control = joint_control or JointControl()
        if not isinstance(self.joint_control, JointControl):
            raise TypeError(f"joint_control must be a JointControl; got {type(self.joint_control).__name__}")
        self.p = load_pybullet()
        self.client = connect(as_count(solver_iterations, "solver_iterations"), render)
        self.bodies = load_robot(self.client, self.robot)
        self.body = self.bodies.body
        self._ground_shapes = ground_shapes(self.client, render)
        self.ground = None
        self.link_names = {j: name for name, j in self.bodies.links.items()}
        self.controller = JointController(self.client, self.bodies, self.robot, self.joint_control)
        n = self.robot.n_joints
        self._lower, self._upper = self.robot.lower_limits, self.robot.upper_limits
        self._s_ref, self._s_dot_ref = np.zeros(n), np.zeros(n)
        self._forces: list[_Force] = []
        self._contacts, self._contacts_step = None, -1
        self.physics_step = 0
        self.episode = 0
        """How many times :meth:`reset` ran (snapshots belong to one episode)."""
        rects = [self.robot.sole_rectangle(f) for f in ct.FEET]
        self._sole_corners = [np.c_[r.corners(), np.ones(4)] for r in rects]
        self._kinematics = None

    # --- episode set-up ---------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulated time since :meth:`reset` (s)."""
        return self.physics_step * PHYSICS_DT

    def reset(self, joint_positions=None, base_pose=None, joint_velocities=None, clearance: float = 0.0) -> None:
        """Start over: new ground, base at ``base_pose`` (4, 4 world pose of ``root_link``), joints at rest.

        ``base_pose=None`` puts the base upright facing +x with the lowest sole corner ``clearance`` m
        above the ground. ``joint_positions`` default to zeros; references are set to them. Clears
        external forces and the clock.
        """
        p, cid, b = self.p, self.client, self.bodies
        s = self.robot.neutral_joints() if joint_positions is None else self.robot.check_joints(joint_positions, "joint_positions")
        s_dot = np.zeros_like(s) if joint_velocities is None else self.robot.check_joints(joint_velocities, "joint_velocities")
        clearance = as_positive(clearance, "clearance", allow_zero=True)
        if base_pose is None:
            H = np.eye(4)
            H[:3, :3] = UPRIGHT_FACING_X
            H[2, 3] = clearance - self.lowest_sole_point(H, s)
        else:
            H = as_transform(base_pose, "base_pose")
        if self.ground is not None:
            p.removeBody(self.ground, physicsClientId=cid)
        self.ground = p.createMultiBody(0, *self._ground_shapes, physicsClientId=cid)
        p.changeDynamics(self.ground, -1, lateralFriction=1.0, physicsClientId=cid)
        quat = _quaternion_xyzw(H[:3, :3])
        p.resetBasePositionAndOrientation(b.body, *p.multiplyTransforms(H[:3, 3].tolist(), quat, *b.base_inertial),
                                          physicsClientId=cid)
        p.resetBaseVelocity(b.body, [0, 0, 0], [0, 0, 0], physicsClientId=cid)
        for i, j in enumerate(b.joints):
            p.resetJointState(b.body, j, s[i], s_dot[i], physicsClientId=cid)
        self._s_ref, self._s_dot_ref = s.copy(), np.zeros_like(s)
        self._forces = []
        self.physics_step = 0
        self._contacts_step = -1
        self.episode += 1
        self.controller.reset()

    def save_state(self) -> SimSnapshot:
        """Save this instant (physics, references, pending forces, joint control) for :meth:`restore_state`.

        Every continuation from a restored snapshot repeats the same future exactly for the same
        commands, and it matches the run that went on without the restore to about 1e-9 (PyBullet's
        in-memory ``restoreState`` is not bit-exact; tested). A snapshot is valid until the next
        :meth:`reset`; :meth:`discard_state` frees its memory.
        """
        state_id = self.p.saveState(physicsClientId=self.client)
        return SimSnapshot(state_id, id(self), self.episode, self.physics_step, (self._s_ref.copy(), self._s_dot_ref.copy()),
                           tuple(self._forces), self.controller.memory())

    def restore_state(self, snapshot: SimSnapshot) -> None:
        """Go back to the instant saved by :meth:`save_state` in the current episode."""
        if not isinstance(snapshot, SimSnapshot):
            raise TypeError(f"snapshot must be a SimSnapshot from save_state(); got {type(snapshot).__name__}")
        if snapshot.owner != id(self):
            raise ValueError("the snapshot was saved by another simulator; restore it in the one that saved it")
        if snapshot.episode != self.episode:
            raise ValueError(f"the snapshot belongs to episode {snapshot.episode}, this simulator is in episode "
                             f"{self.episode}: snapshots are valid until the next reset()")
        self.p.restoreState(snapshot.state_id, physicsClientId=self.client)
        self.physics_step = snapshot.physics_step
        self._s_ref, self._s_dot_ref = (x.copy() for x in snapshot.references)
        self._forces = list(snapshot.forces)
        self.controller.recall(snapshot.controller)
        self._contacts_step = -1

    def discard_state(self, snapshot: SimSnapshot) -> None:
        """Free the memory of a snapshot (it cannot be restored afterwards)."""
        if not isinstance(snapshot, SimSnapshot):
            raise TypeError(f"snapshot must be a SimSnapshot from save_state(); got {type(snapshot).__name__}")
        self.p.removeState(snapshot.state_id, physicsClientId=self.client)

    def lowest_sole_point(self, H_base, s) -> float:
        """Height (m) of the lowest corner of the two sole rectangles for base pose ``H_base`` and joints ``s``."""
        if self._kinematics is None:
            from adherent_lite.kinematics import Kinematics

            self._kinematics = Kinematics.from_robot(self.robot)
        kin = self._kinematics.update(H_base, s)
        return min(float((kin.frame_pose(f) @ c.T)[2].min()) for f, c in zip(("l_sole", "r_sole"), self._sole_corners))

    def set_link_mass_scale(self, scale) -> None:
        """Scale each link's mass and inertia by ``scale`` (33,: base then PyBullet link order); 1 = nominal."""
        b = self.bodies
        scale = as_array(scale, b.nominal_mass.shape, "scale")
        if np.any(scale <= 0):
            raise ValueError("scale must be > 0 for every link")
        for k, j in enumerate(range(-1, len(b.nominal_mass) - 1)):
            self.p.changeDynamics(b.body, j, mass=float(b.nominal_mass[k] * scale[k]),
                                  localInertiaDiagonal=list(b.nominal_inertia[k] * scale[k]), physicsClientId=self.client)

    def set_foot_friction(self, mu: float) -> None:
        """Lateral friction coefficient of both feet (PyBullet multiplies it with the ground's 1.0)."""
        mu = as_positive(mu, "mu", allow_zero=True)
        for foot in self.bodies.feet:
            self.p.changeDynamics(self.body, foot, lateralFriction=mu, physicsClientId=self.client)

    # --- commands ---------------------------------------------------------------------------------
    def set_joint_references(self, s_ref, s_dot_ref=None) -> None:
        """Joint position (and velocity, default 0) references held until changed; (32,) each."""
        self._s_ref = self.robot.check_joints(s_ref, "s_ref").copy()
        self._s_dot_ref = (np.zeros_like(self._s_ref) if s_dot_ref is None
                           else self.robot.check_joints(s_dot_ref, "s_dot_ref").copy())

    def apply_force(self, link: str = "root_link", force=(0.0, 0.0, 0.0), duration: float = PHYSICS_DT,
                    start: float | None = None) -> None:
        """Apply ``force`` (3,, N, inertial frame) at the origin of ``link`` for ``duration`` s from ``start`` (default now)."""
        if link not in self.bodies.links:
            raise ValueError(f"link {link!r} is not a link of the robot; one of {sorted(self.bodies.links)}")
        force = as_array(force, (3,), "force")
        duration = as_positive(duration, "duration")
        first = self.physics_step if start is None else int(round(as_positive(start, "start", allow_zero=True) / PHYSICS_DT))
        self._forces.append(_Force(self.bodies.links[link], tuple(force), first, first + int(round(duration / PHYSICS_DT))))

    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps of 1 ms tracking the current references."""
        for _ in range(as_count(n, "n")):
            self._physics_step(self._s_ref, self._s_dot_ref)

    def track(self, references: np.ndarray, velocities: np.ndarray) -> np.ndarray:
        """Advance ``len(references)`` steps, step ``i`` tracking ``references[i]``, ``velocities[i]`` (n, 32).

        The fast path of the push-recovery environment (no per-step validation beyond the shapes).
        Returns the mean absolute joint torques over the steps (32,). The last row stays the reference.
        """
        references, velocities = np.asarray(references, float), np.asarray(velocities, float)
        n = self.robot.n_joints
        if references.ndim != 2 or references.shape[1] != n or velocities.shape != references.shape:
            raise ValueError(f"references and velocities must both have shape (steps, {n}); "
                             f"got {references.shape} and {velocities.shape}")
        tau_abs = np.zeros(n)
        for ref, vel in zip(references, velocities):
            self._physics_step(ref, vel)
            tau_abs += np.abs(self.controller.torques)
        self._s_ref, self._s_dot_ref = references[-1].copy(), velocities[-1].copy()
        return tau_abs / max(len(references), 1)

    def _physics_step(self, ref, vel) -> None:
        p, cid, body = self.p, self.client, self.body
        k = self.physics_step
        for f in self._forces:
            if f.start <= k < f.end:
                p.applyExternalForce(body, f.link, f.force, self._origin(f.link), p.WORLD_FRAME, physicsClientId=cid)
        self.controller.apply(ref, vel)
        p.stepSimulation(physicsClientId=cid)
        self.physics_step = k + 1
        if self._forces and self._forces[0].end <= k + 1:
            self._forces = [f for f in self._forces if f.end > k + 1]

    # --- measurements -----------------------------------------------------------------------------
    def _origin(self, link: int) -> tuple:
        p, cid = self.p, self.client
        if link == -1:
            pos, orn = p.getBasePositionAndOrientation(self.body, physicsClientId=cid)
            return p.multiplyTransforms(pos, orn, *self.bodies.base_inertial_inv)[0]
        return p.getLinkState(self.body, link, physicsClientId=cid)[4]

    def link_position(self, link: str) -> np.ndarray:
        """World position (3,) of the URDF frame origin of ``link``."""
        if link not in self.bodies.links:
            raise ValueError(f"link {link!r} is not a link of the robot; one of {sorted(self.bodies.links)}")
        return np.asarray(self._origin(self.bodies.links[link]))

    def base_pose(self) -> np.ndarray:
        """World pose (4, 4) of ``root_link``."""
        return self.state()[0]

    def base_velocity(self) -> np.ndarray:
        """Mixed base velocity (6,) [d/dt p_B; omega_B], both in the inertial frame (Eq. 1.2.16)."""
        return self.state()[2][:6]

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint positions and velocities (32,) each."""
        states = self.p.getJointStates(self.body, self.bodies.joints, physicsClientId=self.client)
        return np.array([x[0] for x in states]), np.array([x[1] for x in states])

    def joint_torques(self) -> np.ndarray:
        """Joint torques (32,, Nm) applied during the latest physics step."""
        return self.controller.torques.copy()

    def state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(H_base (4, 4), s (32,), nu (38,))`` with ``nu`` the mixed velocity [v_B; omega_B; s_dot]."""
        p, cid, b = self.p, self.client, self.bodies
        pos, orn = p.getBasePositionAndOrientation(b.body, physicsClientId=cid)
        lin, ang = p.getBaseVelocity(b.body, physicsClientId=cid)
        origin, quat = p.multiplyTransforms(pos, orn, *b.base_inertial_inv)
        H = np.eye(4)
        H[:3, :3] = np.reshape(p.getMatrixFromQuaternion(quat), (3, 3))
        H[:3, 3] = origin
        omega = np.asarray(ang)
        v_origin = np.asarray(lin) + np.cross(omega, H[:3, 3] - np.asarray(pos))
        s, s_dot = self.joint_state()
        return H, s, np.concatenate([v_origin, omega, s_dot])

    def contacts(self) -> ct.ContactState:
        """Contacts with the ground at the current instant (computed once per physics step)."""
        if self._contacts_step != self.physics_step:
            self._contacts = ct.read_contacts(self.p, self.client, self.body, self.ground, self.bodies.feet,
                                              self.link_names)
            self._contacts_step = self.physics_step
        return self._contacts

    def foot_wrenches(self) -> dict[str, np.ndarray]:
        """Wrench [force; torque] (6,) the ground exerts on each foot, inertial frame, about that foot's CoP.

        About the CoP the horizontal torque vanishes (only a yaw torque remains); feet not touching
        give zeros. Keys ``"left"``, ``"right"``. See :meth:`foot_cops` for the points.
        """
        out = {}
        for name in ct.FEET:
            foot = self.contacts().foot(name)
            cop = foot.cop()
            out[name] = foot.wrench(cop) if cop is not None else np.zeros(6)
        return out

    def foot_cops(self) -> dict[str, np.ndarray | None]:
        """Centre of pressure (3,) of each foot on the ground, or None when the foot carries no load."""
        return {name: self.contacts().foot(name).cop() for name in ct.FEET}

    def zmp(self) -> np.ndarray | None:
        """Global ZMP (3,) on the ground from the feet's CoPs and vertical forces (thesis §1.3), or None."""
        return self.contacts().zmp()

    def links_touching_ground(self) -> set[str]:
        """Names of the links other than the feet that touch the ground (a fall)."""
        return set(self.contacts().other_links)

    # --- other bodies, rendering, cleanup -------------------------------------------------------------
    def add_sphere(self, mass: float, radius: float, position, velocity=(0.0, 0.0, 0.0)) -> int:
        """A free sphere (red) at ``position`` moving with ``velocity``; returns its body id."""
        p, cid = self.p, self.client
        shape = p.createCollisionShape(p.GEOM_SPHERE, radius=as_positive(radius, "radius"), physicsClientId=cid)
        visual = p.createVisualShape(p.GEOM_SPHERE, radius=radius, rgbaColor=[0.8, 0.2, 0.2, 1], physicsClientId=cid)
        body = p.createMultiBody(as_positive(mass, "mass"), shape, visual, as_array(position, (3,), "position").tolist(),
                                 physicsClientId=cid)
        p.resetBaseVelocity(body, as_array(velocity, (3,), "velocity").tolist(), [0, 0, 0], physicsClientId=cid)
        return body

    def remove_body(self, body: int) -> None:
        self.p.removeBody(body, physicsClientId=self.client)

    def body_velocity(self, body: int) -> np.ndarray:
        """Linear velocity (3,) of another body's centre of mass."""
        return np.asarray(self.p.getBaseVelocity(body, physicsClientId=self.client)[0])

    def touches_robot(self, body: int) -> bool:
        return bool(self.p.getContactPoints(body, self.body, physicsClientId=self.client))

    def ray_to_robot(self, start, end) -> np.ndarray | None:
        """First point (3,) where the segment ``start -> end`` hits the robot, or None."""
        hit = self.p.rayTest(list(map(float, start)), list(map(float, end)), physicsClientId=self.client)[0]
        return np.asarray(hit[3]) if hit[0] == self.body else None

    def render(self, width: int = 320, height: int = 240, distance: float = 2.0, yaw: float = 50.0,
               pitch: float = -15.0) -> np.ndarray:
        """An RGB frame (height, width, 3) uint8 from PyBullet's TinyRenderer, camera on the base."""
        p, cid = self.p, self.client
        view = p.computeViewMatrixFromYawPitchRoll(self._origin(-1), distance, yaw, pitch, 0.0, 2, physicsClientId=cid)
        proj = p.computeProjectionMatrixFOV(50.0, width / height, 0.05, 20.0, physicsClientId=cid)
        _, _, rgba, _, _ = p.getCameraImage(width, height, view, proj, renderer=p.ER_TINY_RENDERER, physicsClientId=cid)
        return np.reshape(np.asarray(rgba, dtype=np.uint8), (height, width, 4))[:, :, :3].copy()

    def close(self) -> None:
        if self.client is not None:
            try:
                self.p.disconnect(physicsClientId=self.client)
            except Exception:  # already disconnected (e.g. interpreter shutdown)
                pass
            self.client = None

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass


def _quaternion_xyzw(R: np.ndarray) -> tuple:
    """PyBullet's (x, y, z, w) quaternion of a rotation matrix (Shepperd's method, via pinocchio's Quaternion)."""
    import pinocchio as pin

    q = pin.Quaternion(np.asarray(R, float))
    q.normalize()
    return tuple(float(c) for c in q.coeffs())
