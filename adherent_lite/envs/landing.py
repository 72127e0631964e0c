"""Why the thesis' initial state is hard to stand from: where the DCM starts against the feet (ours).

Taught in book/06_push_recovery.ipynb, next to the standing results of Fig. 4.2. Every training
episode (§4.1.3) starts in the air, the joints at N(s_bar_0, 10 deg) with N(0, 90 deg/s) velocities
and the base upright. The noise on hips, knees and ankles moves the feet relative to the centre of
mass, and the joint velocities give it a velocity, so the robot may land with its divergent component
of motion ξ = x + ẋ/ω (Eq. 1.3.16, ω = √(g/z)) already outside the polygon of its soles. In the LIP
(§1.3, :mod:`adherent_lite.envs.capture`) no ZMP inside the feet can then stop it: only a change
of angular momentum, a hop or a step can.

:func:`initial_excursions` measures, at the reset of each episode of
:func:`~adherent_lite.envs.evaluate_standing` (same seeds), the signed distance of the CoM and of
ξ (both horizontal) from :func:`~adherent_lite.envs.capture.feet_polygon` (positive: outside).
:func:`landing_table` adds whether each of a few controllers stood those episodes, and
:func:`success_by_excursion` bins the outcome by the DCM's excursion. The excursion at the reset is
not the one at touch-down (the policy moves the legs in the ~0.1 s of flight), so it predicts the
outcome only on average; chapter 6 shows by how much.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np

from adherent_lite.atomic_files import atomic_write_csv, read_csv_rows
from adherent_lite.checks import as_array, as_count
from adherent_lite.envs.capture import feet_polygon, polygon_signed_distance
from adherent_lite.envs.evaluation import evaluate_standing, standing_env, trial_seeds
from adherent_lite.lip import dcm, omega_from_height

__all__ = ["initial_excursions", "LandingTable", "landing_table", "success_by_excursion", "save_landing_table",
           "load_landing_table"]


def initial_excursions(episodes: int = 100, seed: int = 0, env_kwargs: dict | None = None) -> np.ndarray:
    """(episodes, 2) signed distances [m] of the horizontal CoM and DCM from the feet's polygon at the
    reset of episode k of ``evaluate_standing(..., episodes, seed=seed, env_kwargs=env_kwargs)``
    (positive: outside the polygon). ω is that of the CoM's height above the ground (z = 0)."""
    episodes = as_count(episodes, "episodes")
    env = standing_env(1.0, env_kwargs)
    out = np.empty((episodes, 2))
    try:
        for k, s in enumerate(trial_seeds(seed, episodes)):
            env.reset(seed=s)
            m = env.measurements
            hull = feet_polygon(env)
            xi = dcm(m.com_position[:2], m.com_velocity[:2], omega_from_height(m.com_position[2]))
            out[k] = polygon_signed_distance(m.com_position[:2], hull), polygon_signed_distance(xi, hull)
    finally:
        env.close()
    return out


@dataclass
class LandingTable:
    """Per episode of the standing test: ``com_excursion`` and ``dcm_excursion`` [m] at the reset
    (:func:`initial_excursions`) and, per controller name, ``stood`` (bool) over ``episode_length`` s."""

    seed: int
    episode_length: float
    com_excursion: np.ndarray
    dcm_excursion: np.ndarray
    stood: dict


def landing_table(policies: dict, episodes: int = 100, episode_length: float = 8.0, seed: int = 0,
                  env_kwargs: dict | None = None, progress: bool | None = None, workers: int = 1) -> LandingTable:
    """:func:`initial_excursions` and :func:`~adherent_lite.envs.evaluate_standing` of each of
    ``policies`` (name -> policy) on the same episodes (``workers`` processes each, same results)."""
    if not isinstance(policies, dict) or not policies:
        raise ValueError("policies must be a non-empty dict name -> policy")
    exc = initial_excursions(episodes, seed, env_kwargs)
    stood = {name: evaluate_standing(policy, episodes, episode_length, seed, progress, env_kwargs, workers).success
             for name, policy in policies.items()}
    return LandingTable(int(seed), float(episode_length), exc[:, 0], exc[:, 1], stood)


def success_by_excursion(excursion, stood, edges) -> tuple[np.ndarray, np.ndarray]:
    """Share of episodes stood and their count per bin ``edges[i] <= excursion < edges[i + 1]`` (NaN
    where a bin is empty); ``edges`` increasing, the outer ones may be ±inf.

    >>> rates, counts = success_by_excursion([-0.05, -0.01, 0.02], [True, False, False], [-np.inf, 0.0, np.inf])
    >>> rates.tolist(), counts.tolist()
    ([0.5, 0.0], [2, 1])
    """
    x = as_array(excursion, ("n",), "excursion")
    ok = np.asarray(stood)
    if ok.shape != x.shape or ok.dtype != bool:
        raise ValueError(f"stood must be a bool array shaped like excursion {x.shape}; got {ok.dtype} {ok.shape}")
    e = np.asarray(edges, dtype=float)
    if e.ndim != 1 or len(e) < 2 or np.any(np.isnan(e)) or np.any(np.diff(e) <= 0):
        raise ValueError(f"edges must be an increasing list of at least 2 numbers; got {edges!r}")
    rates, counts = np.full(len(e) - 1, np.nan), np.zeros(len(e) - 1, int)
    for i in range(len(e) - 1):
        inside = (x >= e[i]) & (x < e[i + 1])
        counts[i] = inside.sum()
        if counts[i]:
            rates[i] = ok[inside].mean()
    return rates, counts


_FIXED = ("episode", "reset_seed", "com_excursion_m", "dcm_excursion_m")


def save_landing_table(table: LandingTable, path) -> None:
    """Write ``table`` as a CSV (one row per episode; ``stood_<name>`` columns; the seed and episode
    length in every row), atomically."""
    names = list(table.stood)
    fields = (*_FIXED, *(f"stood_{n}" for n in names), "seed", "episode_length")
    seeds = trial_seeds(table.seed, len(table.dcm_excursion))
    rows = [dict(episode=k, reset_seed=seeds[k], com_excursion_m=f"{table.com_excursion[k]:.6f}",
                 dcm_excursion_m=f"{table.dcm_excursion[k]:.6f}", seed=table.seed, episode_length=table.episode_length,
                 **{f"stood_{n}": int(table.stood[n][k]) for n in names}) for k in range(len(seeds))]
    atomic_write_csv(path, fields, rows)


def load_landing_table(path) -> LandingTable:
    """Read a CSV written by :func:`save_landing_table`."""
    import csv

    with open(path, newline="") as f:
        header = next(csv.reader(f), [])
    names = [h[len("stood_"):] for h in header if h.startswith("stood_")]
    if tuple(header[:4]) != _FIXED or not names or header[-2:] != ["seed", "episode_length"]:
        raise ValueError(f"{path} is not a landing-table CSV: columns {header}")
    rows = read_csv_rows(path, header, "landing-table")
    if not rows or [int(r["episode"]) for r in rows] != list(range(len(rows))):
        raise ValueError(f"{path} must list episodes 0, 1, ... in order")
    seed, length = int(rows[0]["seed"]), float(rows[0]["episode_length"])
    if any(int(r["seed"]) != seed or float(r["episode_length"]) != length for r in rows):
        raise ValueError(f"{path} mixes seeds or episode lengths")
    if [int(r["reset_seed"]) for r in rows] != trial_seeds(seed, len(rows)):
        raise ValueError(f"{path}: reset seeds are not those of seed {seed}")
    col = lambda key: np.array([float(r[key]) for r in rows])  # noqa: E731
    return LandingTable(seed, length, col("com_excursion_m"), col("dcm_excursion_m"),
                        {n: col(f"stood_{n}").astype(bool) for n in names})


def landing_table_main(argv=None) -> int:
    """``adherent-lite landing-table``: initial DCM excursions and whether zero action, the posture return
    (gain 10) and the shipped policy stood, over the standing test's episodes."""
    from adherent_lite.envs.policies import PostureReturnPolicy, ZeroPolicy, load_pretrained_push_policy

    parser = argparse.ArgumentParser(prog="adherent-lite landing-table", description=landing_table_main.__doc__)
    parser.add_argument("--out", required=True, help="CSV file")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0, help="the evaluate_standing seed")
    parser.add_argument("--episode-length", type=float, default=8.0, help="seconds")
    parser.add_argument("--workers", type=int, default=1, help="processes per evaluation (same results)")
    args = parser.parse_args(argv)
    policies = {"zero": ZeroPolicy(), "posture_return": PostureReturnPolicy(10.0),
                "shipped": load_pretrained_push_policy()}
    table = landing_table(policies, args.episodes, args.episode_length, args.seed, progress=True, workers=args.workers)
    save_landing_table(table, args.out)
    inside = table.dcm_excursion <= 0
    print(f"{len(inside)} episodes, DCM outside the feet at the reset in {int((~inside).sum())}; stood: "
          + ", ".join(f"{n} {int(v.sum())} ({int(v[inside].sum())} of the inside ones)" for n, v in table.stood.items()))
    return 0
