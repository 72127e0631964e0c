"""Measuring a trained MANN (thesis §5.5): one-step joint RMSE against the persistence baseline,
scripted joystick generations, footsteps and their displacement from the commanded direction.

Taught in ``book/08_mann.ipynb``.

* :func:`joint_rmse` — RMSE of the predicted joint positions s_i ∈ y_i in degrees (thesis: 3.09° on
  ~10 000 unseen samples), next to the **persistence baseline** ŝ_i = s_{i−1} (the input's own joint
  positions). At 60 Hz consecutive postures differ little, so the baseline is already small; what
  the network adds is the part of the motion it anticipates.
* :func:`crouch_rmse` — the same on the upright and crouched test rows of the crouching dataset.
* :func:`generate` — a :class:`~adherent_lite.mann.generator.TrajectoryGenerator` driven by a
  piecewise-constant joystick script.
* :func:`footsteps` — a new footstep each time the support foot (§5.3.1) changes: the new support
  sole's ground position and yaw at that frame (support chattering between planted feet merged).
* Stopping (does the generator stop when told to, and which inputs drive it):
  :mod:`adherent_lite.mann.stopping`.
* :func:`step_advance` — each footstep from the other foot's last one, in the base's facing frame.
* :func:`footstep_displacement` — our reading of the "mean footstep displacement from the desired
  motion direction" of Figs. 5.6–5.9: for each foot, the line through its first footstep along the
  commanded (world) direction; the mean distance of that foot's later footsteps from it. (A line per
  foot, so the stance width does not count.)

>>> steps = Footsteps(times=np.arange(4.0), feet=np.array(["left", "right", "left", "right"]),
...                   positions=np.array([[0, .05], [.2, -.05], [.4, .06], [.6, -.07]]), yaws=np.zeros(4))
>>> round(footstep_displacement(steps, (1.0, 0.0)), 3)
0.015
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adherent_lite.checks import as_array, as_positive

DIRECTIONS = {"forward": (1.0, 0.0), "backward": (-1.0, 0.0), "left": (0.0, 1.0), "right": (0.0, -1.0)}
"""The four 10 s generations of Figs. 5.6–5.9 (motion direction; facing stays forward)."""


@dataclass(frozen=True)
class JointRMSE:
    """``mann_deg`` / ``persistence_deg``: RMSE over all samples and joints [deg];
    ``per_joint_mann_deg`` / ``per_joint_persistence_deg`` (n_joints,) the same joint by joint."""

    mann_deg: float
    persistence_deg: float
    per_joint_mann_deg: np.ndarray
    per_joint_persistence_deg: np.ndarray


def joint_rmse(Y_hat, Y, X) -> JointRMSE:
    """One-step joint-position RMSE of predictions ``Y_hat`` (N, 101) against ``Y`` (N, 101), and of
    the persistence baseline s_{i−1} read from the inputs ``X`` (N, 137) (layout of
    :data:`~adherent_lite.mann.features.LAYOUT`; with the crouching head block, (N, 113) and
    (N, 161), :data:`~adherent_lite.mann.features.HEAD_LAYOUT`)."""
    from adherent_lite.mann.features import HEAD_LAYOUT, LAYOUT

    Y = np.asarray(Y, dtype=float)
    layout = HEAD_LAYOUT if Y.ndim == 2 and Y.shape[1] == HEAD_LAYOUT.output_size else LAYOUT
    if Y.ndim != 2 or Y.shape[1] != layout.output_size or Y.shape[0] < 1:
        raise ValueError(f"Y must have shape (N, {LAYOUT.output_size}) or (N, {HEAD_LAYOUT.output_size}); got {Y.shape}")
    Y_hat = as_array(Y_hat, Y.shape, "Y_hat")
    X = as_array(X, (Y.shape[0], layout.input_size), "X")
    s = Y[:, layout.y["s"]]
    err_mann = np.degrees(Y_hat[:, layout.y["s"]] - s)
    err_pers = np.degrees(X[:, layout.x["s_prev"]] - s)
    rms = lambda e, axis=None: np.sqrt(np.mean(e ** 2, axis=axis))
    return JointRMSE(float(rms(err_mann)), float(rms(err_pers)), rms(err_mann, 0), rms(err_pers, 0))


def crouch_rmse(model, dataset, crouched_level: float = 0.5) -> dict:
    """One-step :func:`joint_rmse` of ``model`` on the test split of a crouching
    :class:`~adherent_lite.mann.dataset.MannDataset`, for its upright rows (crouch level 0) and its
    crouched ones (level ≥ ``crouched_level``; transitions in between count in neither):
    ``{"upright" | "crouched": {"mann_deg", "persistence_deg", "samples"}}``."""
    crouch = getattr(dataset, "crouch", None)
    if crouch is None:
        raise ValueError("dataset has no crouch levels: build it with build_dataset(crouching=True)")
    test = dataset.mask("test")
    out = {}
    for name, rows in (("upright", test & (crouch == 0)), ("crouched", test & (crouch >= crouched_level))):
        if not rows.any():
            raise ValueError(f"the dataset's test split has no {name} rows")
        X, Y = dataset.X[rows], dataset.Y[rows]
        r = joint_rmse(model.predict(X), Y, X)
        out[name] = {"mann_deg": r.mann_deg, "persistence_deg": r.persistence_deg, "samples": int(rows.sum())}
    return out


def rollout_error(model, trajectory, seconds: float = 10.0, robot=None) -> dict:
    """Autoregressive error against a recorded (held-out) retargeted clip: the generator starts from
    the clip's posture at its first feature frame and, instead of a joystick, is given the clip's own
    future path (P, D, V of its features) as u at every step, for ``seconds``. Returns the joint
    RMSE over the rollout [deg], its growth (RMSE per second, (n_seconds,)), the generator and the
    distances travelled by the clip and by the rollout [m]. The generator starts at rest, so clips
    that start standing compare best."""
    from adherent_lite.mann.features import CURRENT, FPS, LAYOUT, build_features, feature_frames
    from adherent_lite.mann.generator import TrajectoryGenerator
    from adherent_lite.mann.joystick import DesiredTrajectory

    X, _ = build_features(trajectory, robot)
    frames = feature_frames(trajectory.n_frames)
    n = min(int(round(as_positive(seconds, "seconds") * FPS)), len(frames) - 1)
    gen = TrajectoryGenerator(model, robot=robot, initial_joints=X[0, LAYOUT.x["s_prev"]])
    future = slice(CURRENT + 1, None)
    for k in range(1, n + 1):
        P, D, V = (LAYOUT.points(X[k, LAYOUT.x[b]])[future] for b in ("P", "D", "V"))
        gen.step(desired=DesiredTrajectory(P, D, V, 0.0, False))
    generated = gen.trajectory()
    reference = trajectory.joint_positions[frames[0]:frames[0] + n + 1]
    err = np.degrees(generated.joint_positions - reference)
    per_second = [float(np.sqrt(np.mean(err[1 + j * FPS:1 + (j + 1) * FPS] ** 2))) for j in range(n // FPS)]
    ref_xy = trajectory.base_positions[frames[0]:frames[0] + n + 1, :2]
    return {"joint_rmse_deg": float(np.sqrt(np.mean(err[1:] ** 2))), "rmse_per_second_deg": np.array(per_second),
            "generator": gen, "reference_travel_m": float(np.linalg.norm(ref_xy[-1] - ref_xy[0])),
            "generated_travel_m": float(np.linalg.norm(generated.base_positions[-1, :2]
                                                       - generated.base_positions[0, :2]))}


def generate(model, script, duration: float = 10.0, **generator_options):
    """Run a :class:`~adherent_lite.mann.generator.TrajectoryGenerator` for ``duration`` seconds.

    ``script``: [(start time [s], motion_direction, facing_direction[, crouch]), ...] in increasing
    start times, the first at 0; each command holds until the next; the optional ``crouch`` is the
    crouch button (thesis §6.3.2, a crouching model only). Returns the generator (its
    ``trajectory()``, ``states``).
    """
    from adherent_lite.mann.features import FPS
    from adherent_lite.mann.generator import TrajectoryGenerator

    duration = as_positive(duration, "duration")
    script = list(script)
    starts = np.array([float(c[0]) for c in script]) if script else np.zeros(0)
    if not script or starts[0] != 0.0 or np.any(np.diff(starts) <= 0) or any(len(c) not in (3, 4) for c in script):
        raise ValueError("script must be a non-empty list of (start, motion, facing[, crouch]) with increasing "
                         "starts, the first at 0")
    gen = TrajectoryGenerator(model, **generator_options)
    for k in range(1, int(round(duration * FPS)) + 1):
        command = script[int(np.searchsorted(starts, k / FPS, side="right")) - 1]
        gen.step(command[1], command[2], crouch=command[3] if len(command) == 4 else False)
    return gen


@dataclass(frozen=True)
class Footsteps:
    """``times`` (n,) [s], ``feet`` (n,) "left"/"right", ``positions`` (n, 2) sole ground positions,
    ``yaws`` (n,) sole yaw [rad]; ``facing`` (n,) the yaw [rad] of the base's frontal axis (iCub's
    base −x) at each footstep (None when not known)."""

    times: np.ndarray
    feet: np.ndarray
    positions: np.ndarray
    yaws: np.ndarray
    facing: np.ndarray | None = None


def footsteps(trajectory, robot=None, merge_distance: float = 0.04) -> Footsteps:
    """A footstep at the first frame and whenever ``trajectory.support_foot`` changes, except that a
    support change onto a foot lying within ``merge_distance`` [m] of that foot's previous footstep
    is not a new footstep (support chattering between two planted feet; the ADHERENT code merges
    such steps with the same 4 cm)."""
    from adherent_lite.kinematics import Kinematics
    from adherent_lite.robots import icub

    robot = robot or icub()
    merge_distance = as_positive(merge_distance, "merge_distance", allow_zero=True)
    feet = np.asarray(trajectory.support_foot)
    kin = Kinematics.from_robot(robot)
    times, kept, positions, yaws, facing, last = [], [], [], [], [], {}
    for k in np.flatnonzero(np.r_[True, feet[1:] != feet[:-1]]):
        H_sole = kin.update(trajectory.base_poses[k], trajectory.joint_positions[k]).frame_pose(
            robot.sole_rectangle(feet[k]).frame)
        if feet[k] in last and np.hypot(*(H_sole[:2, 3] - last[feet[k]])) < merge_distance:
            continue
        last[feet[k]] = H_sole[:2, 3]
        times.append(trajectory.t[k])
        kept.append(feet[k])
        positions.append(H_sole[:2, 3])
        yaws.append(float(np.arctan2(H_sole[1, 0], H_sole[0, 0])))
        R = trajectory.base_poses[k]
        facing.append(float(np.arctan2(-R[1, 0], -R[0, 0])))
    return Footsteps(np.array(times), np.array(kept), np.array(positions).reshape(-1, 2), np.array(yaws),
                     np.array(facing))


def step_advance(steps: Footsteps) -> dict[str, np.ndarray]:
    """Where each footstep lands from the other foot's last one, in the facing frame of the base at
    that footstep: ``along`` (m,) [m] forward +, ``across`` (m,) [m] left +, ``feet`` (m,) the foot
    that stepped, for every footstep after the first whose foot differs from the previous one's.
    Walking sideways, ``along`` says whether the steps creep forward or backward (the per-step
    reading of the drift that :func:`footstep_displacement` averages).

    Facing +y, a step to the left (−x) that lands 2 cm back, then a closing step 1 cm back:

    >>> steps = Footsteps(times=np.arange(3.0), feet=np.array(["right", "left", "right"]),
    ...                   positions=np.array([[0.05, 0.0], [-0.25, -0.02], [-0.05, -0.03]]), yaws=np.zeros(3),
    ...                   facing=np.full(3, np.pi / 2))
    >>> a = step_advance(steps)
    >>> a["along"].round(3).tolist(), a["across"].round(3).tolist(), a["feet"].tolist()
    ([-0.02, -0.01], [0.3, -0.2], ['left', 'right'])
    """
    if steps.facing is None:
        raise ValueError("steps has no facing yaws: take them from footsteps(trajectory)")
    new = np.flatnonzero(steps.feet[1:] != steps.feet[:-1]) + 1
    d = steps.positions[new] - steps.positions[new - 1]
    c, s = np.cos(steps.facing[new]), np.sin(steps.facing[new])
    return {"along": d[:, 0] * c + d[:, 1] * s, "across": -d[:, 0] * s + d[:, 1] * c, "feet": steps.feet[new]}


def footstep_displacement(steps: Footsteps, direction) -> float:
    """Mean distance [m] of each foot's footsteps from the line through its first one along
    ``direction`` (world, any non-zero planar vector); ValueError when no foot has two footsteps."""
    d = as_array(direction, (2,), "direction")
    if not np.any(d):
        raise ValueError("direction must be a non-zero planar vector")
    normal = np.array([-d[1], d[0]]) / np.hypot(*d)
    distances = []
    for foot in ("left", "right"):
        p = steps.positions[steps.feet == foot]
        distances += list(np.abs((p[1:] - p[0]) @ normal))
    if not distances:
        raise ValueError("footstep_displacement needs at least two footsteps of one foot")
    return float(np.mean(distances))


def direction_tests(model, duration: float = 10.0, robot=None, crouch: bool = False,
                    **generator_options) -> dict[str, dict]:
    """The 10 s forward / backward / left / right generations of Figs. 5.6–5.9: for each, the
    generator, its footsteps, the mean footstep displacement [m] (NaN when no foot stepped twice)
    and the distance travelled along the commanded direction [m]. ``crouch``: the crouch button
    held throughout (a crouching model; thesis §6.4.5 could not walk sideways crouched).
    ``generator_options`` go to the :class:`~adherent_lite.mann.generator.TrajectoryGenerator`
    (e.g. ``joystick_axes``)."""
    out = {}
    for name, direction in DIRECTIONS.items():
        gen = generate(model, [(0.0, direction, (1.0, 0.0), crouch)], duration, robot=robot, **generator_options)
        steps = footsteps(gen.trajectory(), gen.robot)
        stepped = any(np.sum(steps.feet == foot) > 1 for foot in ("left", "right"))
        travelled = gen.states[-1].base_pose[:2, 3] - gen.states[0].base_pose[:2, 3]
        out[name] = {"generator": gen, "footsteps": steps, "travelled_m": float(np.dot(travelled, direction)),
                     "displacement_m": footstep_displacement(steps, direction) if stepped else float("nan")}
    return out


def crouch_report(model, duration: float = 10.0, transition_script=None, robot=None) -> dict:
    """What chapter 10 compares between crouching MANNs (e.g. K = 4 and K = 8), as plain numbers:

    * ``directions``: :func:`direction_tests` upright and with the crouch button held (keys
      ``forward`` … ``right`` and ``forward_crouched`` …): distance travelled along the command
      [m], mean footstep displacement [m], number of footsteps;
    * ``table_6_4``: :func:`~adherent_lite.walking.crouching.generated_head` of the
      ``transition_script`` generation (default: stand 1 s, walk forward upright until 8 s, then
      crouched until 20 s), with its blending coefficients θ (``blending`` (N, K)) for Fig. 6.15.
    """
    from adherent_lite.walking.crouching import generated_head

    script = transition_script or [(0.0, (0.0, 0.0), (1.0, 0.0)), (1.0, (1.0, 0.0), (1.0, 0.0)),
                                   (8.0, (1.0, 0.0), (1.0, 0.0), True)]
    directions = {}
    for crouch in (False, True):
        for name, r in direction_tests(model, duration, robot=robot, crouch=crouch).items():
            directions[name + ("_crouched" if crouch else "")] = {
                "travelled_m": r["travelled_m"], "displacement_m": r["displacement_m"],
                "footsteps": int(len(r["footsteps"].times))}
    ends = [c[0] for c in script]
    gen = generate(model, script, max(20.0, ends[-1] + 6.0), robot=robot)
    traj = gen.trajectory()
    return {"directions": directions, "table_6_4": generated_head(traj), "t": traj.t,
            "blending": traj.metadata["blending"], "trajectory": traj}
