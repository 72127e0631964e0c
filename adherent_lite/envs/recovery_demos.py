"""Searched recoveries as demonstrations for a policy (ours, not in the thesis), resumable.

:mod:`adherent_lite.envs.recovery_search` shows that a receding-horizon search with the simulator as
its model stands most 200 N pushes that the trained policy does not. This module turns that search
into a **teacher**: :func:`record_recovery_demos` runs it on random planar pushes (magnitude and
direction drawn per trial, initial states from seeds disjoint from the evaluation's) and saves, per
trial, the observations the robot produced and the reference velocities the search chose, one
``.npz`` file each (written atomically, so an interrupted run resumes at the first missing file);
with a ``student`` policy acting while the search labels, the same call is a DAgger round.
:func:`load_recovery_demos` stacks the (observation, action) pairs of the trials that stood and
:func:`clone_recovery_policy` fits an actor to them (behaviour cloning).

:func:`replay_sensitivity` replays the recorded actions open loop with a little noise: how exactly a
student would have to imitate them. :func:`record_policy_demos` records a feedback policy's recoveries
in the same format, as its control.

Command line: ``adherent-lite record-recoveries --out DIR --trials 40 --jobs 2``.
"""

from __future__ import annotations

import argparse
import dataclasses
import io
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from adherent_lite.atomic_files import atomic_write_bytes
from adherent_lite.checks import as_count, as_real
from adherent_lite.envs.evaluation import process_map, progress_bar, trial_seeds
from adherent_lite.envs.observation import N_CONTROLLED
from adherent_lite.envs.policies import (PostureReturnPolicy, load_pretrained_push_policy, load_push_policy,
                                         save_push_policy)
from adherent_lite.envs.recovery_grid import PROTOCOL, default_settings
from adherent_lite.envs.push_protocol import policy_recovery, replay_recovery
from adherent_lite.envs.recovery_search import CEMSettings, receding_horizon_recovery
from adherent_lite.envs.warm_start import clone_into_actor, collect_teacher_states

DEMO_SEED = 10_000
"""Default seed of the demonstrations' trials (the chapter's evaluations use seeds 0 and 200)."""
KEYS = ("observations", "actions", "executed", "success", "magnitude", "angle", "seed", "rollouts", "wall_s",
        *PROTOCOL)


@dataclass(frozen=True)
class RecoveryDemos:
    """Stacked demonstrations: the (observation, the search's action) pairs of the trials that stood."""

    observations: np.ndarray  # (N, 62)
    actions: np.ndarray  # (N, 23) reference velocities, rad/s
    trials: int  # trials read
    stood: int  # trials whose pairs are included
    magnitudes: np.ndarray  # (trials,) N
    angles: np.ndarray  # (trials,) rad
    success: np.ndarray  # (trials,) bool


def demo_trials(trials: int, seed: int = DEMO_SEED, magnitudes=(150.0, 220.0)) -> list[dict]:
    """The drawn pushes: per trial a magnitude uniform in ``magnitudes`` (N), a uniform direction and a reset seed."""
    trials = as_count(trials, "trials")
    low, high = (as_real(m, "magnitudes") for m in magnitudes)
    if not 0 <= low <= high:
        raise ValueError(f"magnitudes must be a range (low, high) with 0 <= low <= high; got {magnitudes}")
    draws = np.random.default_rng(seed).random((trials, 2))
    return [dict(index=i, magnitude=float(low + (high - low) * u), angle=float(2 * np.pi * v), seed=s)
            for i, ((u, v), s) in enumerate(zip(draws, trial_seeds(seed, trials)))]


def _demo_bytes(r, seed: int, protocol: dict, wall_s: float) -> bytes:
    n = len(r.actions)
    buf = io.BytesIO()
    np.savez(buf, observations=r.observations[:n].astype(np.float32), actions=r.planned.astype(np.float32),
             executed=r.actions.astype(np.float32), success=r.success, **{k: protocol[k] for k in PROTOCOL},
             magnitude=r.magnitude, angle=r.angle, seed=seed, rollouts=r.rollouts, wall_s=wall_s)
    return buf.getvalue()


def _record(job: dict) -> tuple[int, bytes]:
    t0 = time.perf_counter()
    options = dict(job["options"])
    if job["student"] is not None:
        options["executor"] = load_push_policy(job["student"])
    r = receding_horizon_recovery(job["magnitude"], job["angle"], job["settings"], seed=job["seed"], **options)
    return job["index"], _demo_bytes(r, job["seed"], job["options"], time.perf_counter() - t0)


def _policy_demo(job: tuple) -> bytes:
    policy, magnitude, angle, reset_seed = job
    t0 = time.perf_counter()
    r = policy_recovery(policy, magnitude, angle, seed=reset_seed, **PROTOCOL)
    return _demo_bytes(r, reset_seed, PROTOCOL, time.perf_counter() - t0)


def record_policy_demos(policy, out_dir, magnitude: float, directions: int = 12, seed: int = 200,
                        workers: int = 1) -> RecoveryDemos:
    """The same files for a feedback ``policy`` (:func:`~adherent_lite.envs.push_protocol.policy_recovery`).

    One trial per direction of a ``magnitude`` N planar push, with the first initial state of the
    planar-push protocol of ``seed``: the control for :func:`replay_sensitivity`. ``workers``:
    processes (:func:`~adherent_lite.envs.evaluation.process_map`; ``policy`` is pickled to them).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    directions = as_count(directions, "directions")
    reset_seed = trial_seeds(seed, 1)[0]
    jobs = [(policy, magnitude, 2 * np.pi * j / directions, reset_seed) for j in range(directions)]
    for j, data in enumerate(process_map(_policy_demo, jobs, workers)):
        atomic_write_bytes(out / f"demo_{j:05d}.npz", data)
    return load_recovery_demos(out)


def record_recovery_demos(out_dir, trials: int, seed: int = DEMO_SEED, magnitudes=(150.0, 220.0),
                          settings: CEMSettings | None = None, persist_iterations: int = 8, student=None,
                          student_probability: float = 1.0, jobs: int = 1, progress: bool | None = None,
                          **options) -> RecoveryDemos:
    """Run the receding-horizon search on ``trials`` drawn pushes; files already in ``out_dir`` are kept.

    ``student``: the path of a push-policy file that acts in each replan segment with probability
    ``student_probability`` while the search labels its states (a DAgger round); the saved
    ``actions`` are always the search's, ``executed`` what the robot did.

    Defaults: the shipped persistent search (24 x 2 + ``persist_iterations``, replanning until the
    check) in the planar-push protocol (:data:`~adherent_lite.envs.recovery_grid.PROTOCOL`, 2 deg
    initial noise); ``options`` go to :func:`receding_horizon_recovery`. Returns the whole directory.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    jobs = as_count(jobs, "jobs")
    options = {**PROTOCOL, "tail": 0.8, **options}
    options.setdefault("control_time", options["check_time"] - options["push_time"])
    options["persist_iterations"] = as_count(persist_iterations, "persist_iterations", minimum=0)
    settings = settings or default_settings("mpc")
    if student is not None:
        load_push_policy(student)  # fail here, not in a worker
        student = str(student)
        options["executor_probability"] = student_probability
    todo = [dict(t, settings=settings, options=options, student=student) for t in demo_trials(trials, seed, magnitudes)
            if not (out / f"demo_{t['index']:05d}.npz").exists()]
    with progress_bar(len(todo), "recovery demonstrations", progress) as bar:
        for index, data in process_map(_record, todo, jobs):
            atomic_write_bytes(out / f"demo_{index:05d}.npz", data)
            bar.update()
    return load_recovery_demos(out)


def load_recovery_demos(out_dir, successful_only: bool = True, skip_steps: int = 1) -> RecoveryDemos:
    """Stack the demonstrations in ``out_dir`` (only the trials that stood unless ``successful_only`` is False).

    The first ``skip_steps`` pairs of each trial are left out: the search plans its first step at the
    push onset knowing the push, while the observation of that instant does not show it yet (the CoM
    velocity changes one agent step later), so no policy of the observation could follow that label.
    """
    skip_steps = as_count(skip_steps, "skip_steps", minimum=0)
    files = sorted(Path(out_dir).glob("demo_*.npz"))
    if not files:
        raise FileNotFoundError(f"no demo_*.npz files in {out_dir}")
    obs, act, mags, angles, success = [], [], [], [], []
    for f in files:
        with np.load(f) as d:
            if set(d.files) != set(KEYS):
                raise ValueError(f"{f} is not a recovery demonstration: keys {sorted(d.files)}, expected {sorted(KEYS)}")
            o, a = d["observations"], d["actions"]
            if o.ndim != 2 or o.shape[1] != 62 or a.shape != (len(o), N_CONTROLLED):
                raise ValueError(f"{f}: observations {o.shape} and actions {a.shape} do not pair up as (N, 62), (N, 23)")
            mags.append(float(d["magnitude"]))
            angles.append(float(d["angle"]))
            success.append(bool(d["success"]))
            if success[-1] or not successful_only:
                obs.append(o[skip_steps:])
                act.append(a[skip_steps:])
    cat = (lambda xs, d: np.concatenate(xs).astype(float) if xs else np.zeros((0, d)))
    return RecoveryDemos(cat(obs, 62), cat(act, N_CONTROLLED), len(files), len(obs), np.array(mags), np.array(angles),
                         np.array(success))


def _stood(path: Path) -> bool:
    with np.load(path) as d:
        return bool(d["success"])


def replay_sensitivity(out_dir, action_noise: float, noise_steps: int | None = None, noise_seeds: int = 3,
                       trials: int | None = None, workers: int = 1) -> tuple[int, int]:
    """How many open-loop replays of the stood demonstrations in ``out_dir`` still stand under action noise.

    Each stood trial (the first ``trials`` of them) is replayed ``noise_seeds`` times from its own
    push and initial state with N(0, ``action_noise``) rad/s on its first ``noise_steps`` executed
    actions (:func:`~adherent_lite.envs.push_protocol.replay_recovery`). Returns ``(stood, replays)``.
    The search did not ask for robustness, so this measures how exactly a student must imitate it.
    ``workers``: processes (:func:`~adherent_lite.envs.evaluation.process_map`; same results).
    """
    files = [f for f in sorted(Path(out_dir).glob("demo_*.npz")) if _stood(f)]
    if not files:
        raise FileNotFoundError(f"no stood demonstrations in {out_dir}")
    files = files[:None if trials is None else as_count(trials, "trials")]
    jobs = []
    for f in files:
        with np.load(f) as d:
            for k in range(as_count(noise_seeds, "noise_seeds") if action_noise else 1):
                jobs.append(dict(magnitude=float(d["magnitude"]), angle=float(d["angle"]), actions=d["executed"],
                                 action_noise=action_noise, noise_steps=noise_steps, noise_seed=k, seed=int(d["seed"]),
                                 **{key: float(d[key]) for key in PROTOCOL}))
    stood = [ok for ok, _ in process_map(_replay, jobs, workers)]
    return sum(stood), len(stood)


def _replay(job: dict) -> tuple[bool, float | None]:
    return replay_recovery(**job)


def clone_recovery_policy(demos: RecoveryDemos, out_path, base=None, posture_states: int = 10_000,
                          demo_repeats: int = 1, epochs: int = 30, lr: float = 1e-3, seed: int = 0,
                          progress: bool | None = None) -> dict:
    """Behaviour cloning onto the searched recoveries; writes a push-policy file at ``out_path``.

    The actor of ``base`` (a push-policy file; default the shipped policy) is fitted by
    :func:`~adherent_lite.envs.warm_start.clone_into_actor` to the demonstration pairs (each repeated
    ``demo_repeats`` times) together with ``posture_states`` states of the posture-return controller of
    the warm start (gain 10 /s, N(0, 0.3) action noise, no pushes), so that it still stands where
    nobody pushes. ``base`` must not normalize observations (the warm start's actors do not). Returns
    the training summary, also stored in the file's metadata.
    """
    if not isinstance(demos, RecoveryDemos):
        raise TypeError(f"demos must be a RecoveryDemos (load_recovery_demos); got {type(demos).__name__}")
    if len(demos.observations) == 0:
        raise ValueError("demos hold no pairs (no trial stood)")
    policy = load_pretrained_push_policy(base)
    if policy.obs_stats is not None:
        raise ValueError("base normalizes observations; clone_recovery_policy fits raw observations")
    repeats = as_count(demo_repeats, "demo_repeats")
    obs, act = [np.repeat(demos.observations, repeats, axis=0)], [np.repeat(demos.actions, repeats, axis=0)]
    if as_count(posture_states, "posture_states", minimum=0):
        o, a = collect_teacher_states(PostureReturnPolicy(10.0), posture_states, seed=seed,
                                      env_kwargs=dict(pushes=False), progress=progress)
        obs.append(o)
        act.append(a)
    losses = clone_into_actor(policy.actor, np.concatenate(obs), np.concatenate(act), epochs=epochs, lr=lr, seed=seed)
    info = dict(demo_trials=demos.trials, demo_trials_stood=demos.stood, demo_pairs=len(demos.observations),
                demo_repeats=demo_repeats, posture_states=posture_states, epochs=epochs, lr=lr, seed=seed,
                base=str(base) if base is not None else "shipped", final_mse=losses[-1])
    save_push_policy(out_path, policy.actor, policy.action_low, policy.action_high, policy.action_mode, None, info)
    return info


def record_recoveries_main(argv=None) -> int:
    """``adherent-lite record-recoveries``: searched recoveries from random planar pushes, saved as demonstrations."""
    parser = argparse.ArgumentParser(prog="adherent-lite record-recoveries", description=record_recoveries_main.__doc__)
    parser.add_argument("--out", required=True, help="directory of demo_*.npz files (resumed if it exists)")
    parser.add_argument("--trials", type=int, required=True)
    parser.add_argument("--seed", type=int, default=DEMO_SEED)
    parser.add_argument("--magnitudes", type=float, nargs=2, default=[150.0, 220.0], metavar=("LOW", "HIGH"),
                        help="push magnitudes drawn uniformly in [LOW, HIGH] N")
    parser.add_argument("--persist-iterations", type=int, default=8)
    parser.add_argument("--population", type=int, default=None, help="CEM candidates per iteration")
    parser.add_argument("--student", default=None, help="policy file that acts while the search labels (DAgger)")
    parser.add_argument("--student-probability", type=float, default=1.0,
                        help="probability that the student acts in a replan segment (default 1)")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes")
    args = parser.parse_args(argv)
    settings = default_settings("mpc")
    if args.population is not None:
        settings = dataclasses.replace(settings, population=args.population, elites=max(1, args.population // 5))
    demos = record_recovery_demos(args.out, args.trials, args.seed, args.magnitudes, settings, args.persist_iterations,
                                  args.student, args.student_probability, args.jobs, progress=True)
    print(f"{demos.stood} of {demos.trials} searched recoveries stood: {len(demos.observations)} demonstration pairs")
    return 0
