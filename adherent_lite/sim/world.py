"""The PyBullet world of the simulated iCub v2.7: client, robot body, ground (taught in book/06_push_recovery.ipynb).

Everything that talks to PyBullet for the whole book goes through :mod:`adherent_lite.sim`; this
module holds the set-up that does not change during an episode:

* **Robot.** ``robot.pybullet_urdf()`` (iCubGazeboV2_7 with its fixed joints lumped by
  :func:`adherent_lite.urdf.lump_fixed_joints`, 33.06 kg: PyBullet's own ``URDF_MERGE_FIXED_LINKS``
  misplaces merged centres of mass) loaded with ``URDF_USE_INERTIA_FROM_FILE``. PyBullet lists the 32
  revolute joints in URDF order, so they are mapped *by name* to ``robot.joint_names`` (the neck
  comes after the right arm in PyBullet, before it in pinocchio). Masses, CoMs and inertias equal
  pinocchio's (tests/test_envs_push_recovery.py). No self-collisions, no artificial air drag (PyBullet's
  default 0.04 link damping is set to 0); the URDF's viscous joint damping (1 Nm s/rad) stays.
* **Ground.** A thick box whose top face is z = 0, not a ``GEOM_PLANE``: a plane's bounding box is
  infinite, so every link would reach the narrow phase at every step (~35 % slower; the feet's
  contacts are the same to 1e-3 in the CoP). It is re-created at every reset, which drops the contact
  manifolds of the previous episode: an episode depends only on its own inputs.
* **Solver.** 1 kHz fixed step, sorted overlapping pairs (without them the contact order, hence the
  round-off, depends on the client's history).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from dataclasses import dataclass

import numpy as np

PHYSICS_DT = 1e-3
"""Physics period (s): 1 kHz, like the thesis' Gazebo set-up (§4.1)."""

GRAVITY = 9.81
"""Gravity acceleration (m/s^2) used by the simulator (the same value as :data:`adherent_lite.lip.GRAVITY`)."""

GROUND_HALF_EXTENTS = (50.0, 50.0, 0.5)
"""Half sizes (m) of the ground box, whose top face is the plane z = 0."""


@contextlib.contextmanager
def quiet_output(fds=(1,)):
    """Silence C-level output on file descriptors ``fds`` (1 = stdout, 2 = stderr) for the ``with`` block.

    PyBullet prints its URDF log to stdout and its build banner to stderr from C, where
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


def load_pybullet():
    """The ``pybullet`` module, imported quietly on first use (its import prints a banner on stderr)."""
    if "pybullet" not in sys.modules:
        with quiet_output((1, 2)):
            import pybullet  # noqa: F401
    return sys.modules["pybullet"]


@dataclass(frozen=True)
class RobotBody:
    """Indices of the robot in one PyBullet client, mapped to the model's names.

    ``joints[i]`` is the PyBullet joint index of ``robot.joint_names[i]``; ``links`` maps every link
    name (the base included, index -1) to its PyBullet index; ``feet`` are the ankle-roll child
    links (``l_foot``, ``r_foot``) that carry the sole collision boxes. ``base_inertial`` is the pose
    of the base's inertial frame in its URDF frame (PyBullet's base pose is its CoM).
    """

    body: int
    joints: tuple[int, ...]
    links: dict
    feet: tuple[int, int]
    base_inertial: tuple
    base_inertial_inv: tuple
    nominal_mass: np.ndarray
    nominal_inertia: np.ndarray
    effort_limits: np.ndarray
    urdf_damping: np.ndarray


def connect(solver_iterations: int, render: bool = False):
    """A new DIRECT client with gravity, the 1 kHz step and deterministic contact ordering; returns its id."""
    p = load_pybullet()
    cid = p.connect(p.DIRECT)
    p.setGravity(0, 0, -GRAVITY, physicsClientId=cid)
    p.setPhysicsEngineParameter(fixedTimeStep=PHYSICS_DT, numSolverIterations=int(solver_iterations),
                                deterministicOverlappingPairs=1, physicsClientId=cid)
    return cid


def load_robot(cid: int, robot) -> RobotBody:
    """Load the lumped iCub URDF into client ``cid`` and map its joints and links by name."""
    p = load_pybullet()
    with quiet_output((1,)):
        body = p.loadURDF(robot.pybullet_urdf(), flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
    n = p.getNumJoints(body, physicsClientId=cid)
    infos = [p.getJointInfo(body, j, physicsClientId=cid) for j in range(n)]
    pb_names = [info[1].decode() for info in infos]
    if sorted(pb_names) != sorted(robot.joint_names):
        raise RuntimeError(f"PyBullet joints {pb_names} do not match the model's {robot.joint_names}")
    joints = tuple(pb_names.index(name) for name in robot.joint_names)
    links = {p.getBodyInfo(body, physicsClientId=cid)[0].decode(): -1}
    links.update({info[12].decode(): j for j, info in enumerate(infos)})
    feet = (joints[robot.joint_index("l_ankle_roll")], joints[robot.joint_index("r_ankle_roll")])
    dyn = [p.getDynamicsInfo(body, j, physicsClientId=cid) for j in range(-1, n)]
    base_inertial = (dyn[0][3], dyn[0][4])
    # Motors off (PyBullet enables velocity motors by default); no artificial air drag.
    p.setJointMotorControlArray(body, list(range(n)), p.VELOCITY_CONTROL, forces=[0.0] * n, physicsClientId=cid)
    for j in range(-1, n):
        p.changeDynamics(body, j, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid)
    return RobotBody(body=body, joints=joints, links=links, feet=feet, base_inertial=base_inertial,
                     base_inertial_inv=p.invertTransform(*base_inertial),
                     nominal_mass=np.array([d[0] for d in dyn]), nominal_inertia=np.array([d[2] for d in dyn]),
                     effort_limits=np.array([infos[j][10] for j in joints]),
                     urdf_damping=np.array([infos[j][6] for j in joints]))


def ground_shapes(cid: int, visual: bool) -> tuple[int, int]:
    """Collision (and, for rendering, a thin visual) shape of the ground box."""
    p = load_pybullet()
    collision = p.createCollisionShape(p.GEOM_BOX, halfExtents=GROUND_HALF_EXTENTS,
                                       collisionFramePosition=[0, 0, -GROUND_HALF_EXTENTS[2]], physicsClientId=cid)
    shape = -1
    if visual:
        shape = p.createVisualShape(p.GEOM_BOX, halfExtents=[5, 5, 0.0005], rgbaColor=[0.85, 0.85, 0.85, 1],
                                    visualFramePosition=[0, 0, -0.0005], physicsClientId=cid)
    return collision, shape
