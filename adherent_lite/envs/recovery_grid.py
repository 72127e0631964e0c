"""Searched recoveries over the planar-push grid of §4.3.3 (Fig. 4.5 protocol), resumable (ours, not in the thesis).

:func:`searched_recovery_grid` runs one search of :mod:`adherent_lite.envs.recovery_search` per
(magnitude, direction, trial) of the :func:`~adherent_lite.envs.evaluate_planar_pushes` protocol, with
the same trial seeds (so the initial states are those the policies are evaluated on), and writes one
CSV row per finished trial through an atomic replace: an interrupted run resumes where it stopped.
:func:`load_searched_recoveries` reads the CSV back as a :class:`~adherent_lite.envs.PlanarPushResult`,
so the success-map plots of chapter 6 draw it next to the policies.

Command line: ``adherent-lite search-recovery --out FILE.csv --magnitudes 200 --directions 12``.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

from adherent_lite.atomic_files import atomic_write_csv, read_csv_rows
from adherent_lite.checks import as_choice, as_count
from adherent_lite.envs.evaluation import PlanarPushResult, process_map, progress_bar, protocol_values, trial_seeds
from adherent_lite.envs.recovery_search import CEMSettings, receding_horizon_recovery, search_recovery

FIELDS = ("magnitude", "direction", "directions", "angle", "trial", "trials", "seed", "method", "success", "fall_time",
          "rollouts", "wall_s")
METHODS = ("mpc", "open_loop")
PROTOCOL = dict(friction=1.0, joint_noise_deg=2.0, push_time=3.0, check_time=7.0, duration=0.2)
"""The planar-push protocol of :func:`~adherent_lite.envs.evaluate_planar_pushes` (thesis §4.3.3)."""


def default_settings(method: str) -> CEMSettings:
    """The searches shipped in data/: 24 candidates x 2 iterations of 1.2 s plans per replan for "mpc"."""
    return CEMSettings(population=24, iterations=2, horizon=1.2) if method == "mpc" else CEMSettings()


def _run_trial(job: dict) -> dict:
    search = receding_horizon_recovery if job["method"] == "mpc" else search_recovery
    t0 = time.perf_counter()
    r = search(job["magnitude"], job["angle"], job["settings"], seed=job["seed"], **job["options"])
    return {**{k: job[k] for k in ("magnitude", "direction", "directions", "angle", "trial", "trials", "seed", "method")},
            "success": int(r.success), "fall_time": "" if r.fall_time is None else round(float(r.fall_time), 3),
            "rollouts": r.rollouts, "wall_s": round(time.perf_counter() - t0, 1)}


def _read_rows(path: Path) -> list[dict]:
    return read_csv_rows(path, FIELDS, "searched-recovery")


def _write_rows(path: Path, rows: list[dict]) -> None:
    atomic_write_csv(path, FIELDS, sorted(rows, key=lambda r: (float(r["magnitude"]), int(r["direction"]), int(r["trial"]))))


def searched_recovery_grid(out, magnitudes, directions: int = 12, trials: int = 1, seed: int = 0, method: str = "mpc",
                           settings: CEMSettings | None = None, jobs: int = 1, progress: bool | None = None,
                           **options) -> PlanarPushResult:
    """Search a recovery for every (magnitude, direction, trial); rows already in ``out`` are kept.

    ``method`` "mpc" (:func:`receding_horizon_recovery`) or "open_loop" (:func:`search_recovery`);
    ``options`` are passed to it (protocol defaults :data:`PROTOCOL`); ``jobs`` worker processes.
    Returns the whole file as a :class:`PlanarPushResult`.
    """
    out = Path(out)
    mags = protocol_values(magnitudes, "magnitudes")
    directions, trials, jobs = as_count(directions, "directions"), as_count(trials, "trials"), as_count(jobs, "jobs")
    method = as_choice(method, "method", METHODS)
    settings = settings or default_settings(method)
    options = {**PROTOCOL, **options}
    if method == "mpc":  # replan until the check: holding the references after a step can still topple it
        options.setdefault("control_time", options["check_time"] - options["push_time"])
        options.setdefault("tail", 0.8)
    rows = _read_rows(out)
    done = {(float(r["magnitude"]), int(r["direction"]), int(r["trial"]), r["method"]) for r in rows}
    angles = 2.0 * np.pi * np.arange(directions) / directions
    jobs_todo = [dict(magnitude=float(m), direction=j, directions=directions, angle=float(angles[j]), trial=k,
                      trials=trials, seed=s, method=method, settings=settings, options=options)
                 for m in mags for j in range(directions) for k, s in enumerate(trial_seeds(seed, trials))
                 if (float(m), j, k, method) not in done]
    with progress_bar(len(jobs_todo), f"searched recoveries ({method})", progress) as bar:
        for row in process_map(_run_trial, jobs_todo, jobs):
            rows.append(row)
            _write_rows(out, rows)
            bar.update()
    return load_searched_recoveries(out, method=method)


def load_searched_recoveries(path, method: str = "mpc") -> PlanarPushResult:
    """The ``method`` rows of a :func:`searched_recovery_grid` CSV as a :class:`PlanarPushResult` (full grid required)."""
    method = as_choice(method, "method", METHODS)
    rows = [r for r in _read_rows(Path(path)) if r["method"] == method]
    if not rows:
        raise ValueError(f"{path} has no rows for method {method!r}")
    mags = np.array(sorted({float(r["magnitude"]) for r in rows}))
    sizes = {(int(r["directions"]), int(r["trials"])) for r in rows}
    if len(sizes) != 1:
        raise ValueError(f"{path} mixes grids of different sizes (directions, trials): {sorted(sizes)}")
    (directions, trials), = sizes
    success = np.zeros((len(mags), directions, trials), bool)
    fall_times = np.full(success.shape, np.nan)
    seen = np.zeros(success.shape, bool)
    for r in rows:
        i, j, k = int(np.searchsorted(mags, float(r["magnitude"]))), int(r["direction"]), int(r["trial"])
        success[i, j, k], seen[i, j, k] = r["success"] == "1", True
        if r["fall_time"]:
            fall_times[i, j, k] = float(r["fall_time"])
    if not seen.all():
        raise ValueError(f"{path}: {int((~seen).sum())} of {seen.size} (magnitude, direction, trial) cells are missing "
                         "(an interrupted run: rerun the same command to finish it)")
    angles = 2.0 * np.pi * np.arange(directions) / directions
    return PlanarPushResult(mags, angles, success, fall_times, PROTOCOL["friction"], PROTOCOL["duration"],
                            PROTOCOL["push_time"], PROTOCOL["check_time"])


def search_recovery_main(argv=None) -> int:
    """``adherent-lite search-recovery``: search recoveries over a planar-push grid (a feasibility measurement)."""
    parser = argparse.ArgumentParser(prog="adherent-lite search-recovery", description=search_recovery_main.__doc__)
    parser.add_argument("--out", required=True, help="CSV file (resumed if it exists)")
    parser.add_argument("--magnitudes", type=float, nargs="+", default=[200.0], help="push magnitudes, N (default 200)")
    parser.add_argument("--directions", type=int, default=12)
    parser.add_argument("--trials", type=int, default=1, help="initial states per cell (the protocol's seeds)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--method", choices=METHODS, default="mpc")
    parser.add_argument("--population", type=int, default=None, help="CEM candidates per iteration")
    parser.add_argument("--iterations", type=int, default=None, help="CEM iterations per plan")
    parser.add_argument("--horizon", type=float, default=None, help="planned seconds")
    parser.add_argument("--control-time", type=float, default=None,
                        help="mpc: seconds of replanning after the push onset (default: until the check)")
    parser.add_argument("--persist-iterations", type=int, default=0,
                        help="mpc: up to this many more CEM iterations in a replan where no candidate stood")
    parser.add_argument("--reaction-steps", type=int, default=0,
                        help="mpc: agent steps after the onset held by the posture controller before the first search")
    parser.add_argument("--action-noise", type=float, default=0.0,
                        help="mpc: std (rad/s) of Gaussian noise on every executed action (a robustness check)")
    parser.add_argument("--joint-noise-deg", type=float, default=PROTOCOL["joint_noise_deg"])
    parser.add_argument("--friction", type=float, default=PROTOCOL["friction"])
    parser.add_argument("--jobs", type=int, default=1, help="worker processes")
    args = parser.parse_args(argv)
    changes = {k: v for k, v in dict(population=args.population, iterations=args.iterations, horizon=args.horizon).items()
               if v is not None}
    if "population" in changes:
        changes["elites"] = max(1, changes["population"] // 5)
    settings = dataclasses.replace(default_settings(args.method), **changes)
    res = searched_recovery_grid(args.out, args.magnitudes, args.directions, args.trials, args.seed, args.method,
                                 settings, args.jobs, progress=True, joint_noise_deg=args.joint_noise_deg,
                                 friction=args.friction,
                                 **({} if args.control_time is None else {"control_time": args.control_time}),
                                 **({"persist_iterations": args.persist_iterations} if args.persist_iterations else {}),
                                 **({"reaction_steps": args.reaction_steps} if args.reaction_steps else {}),
                                 **({"action_noise": args.action_noise} if args.action_noise else {}))
    for m, rate in zip(res.magnitudes, res.success_rate.mean(axis=1)):
        print(f"{m:6.0f} N: searched recoveries stand in {rate:.0%} of the trials")
    return 0
