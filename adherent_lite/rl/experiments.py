"""The chapter's Pendulum-v1 experiments: REINFORCE vs PPO learning curves (book chapter 5).

Taught in ``book/05_policy_gradients_ppo.ipynb``.

:data:`PENDULUM_ALGORITHMS` holds the two configurations compared, both run by :class:`PPO`:

* ``"ppo"`` — the ``pendulum`` preset (clipped surrogate of Eq. 2.2.38, 10 epochs of minibatch
  Adam steps per 4096-step batch);
* ``"reinforce"`` — vanilla policy gradient with a learned baseline: ``L^PG`` (Eq. 2.2.35) with
  lambda = 1, so Â_t = G_t - V(s_t) (the Monte-Carlo return of Eq. 2.2.31 minus a baseline), one
  gradient step per batch of 800 transitions (4 envs x one 200-step episode each): every sample
  is used once, as Eq. (2.2.32) requires, since after a step the data are off-policy.

:func:`pendulum_learning_curves` trains every (algorithm, seed) and writes one CSV log per run
(and optionally the final PPO checkpoint); it is what made the curves shipped in ``data/rl/``::

    python -m adherent_lite.rl.experiments --out data/rl --timesteps 200000 --seeds 0 1 2

:func:`read_log_csv` reads such a log back as numpy columns.
"""

from __future__ import annotations

import argparse
import csv
import os
from pathlib import Path
from types import MappingProxyType

import numpy as np

from adherent_lite.checks import as_count
from adherent_lite.rl.config import PRESETS
from adherent_lite.rl.ppo import PPO

PENDULUM_ALGORITHMS = MappingProxyType({
    "ppo": PRESETS["pendulum"],
    "reinforce": MappingProxyType({
        **PRESETS["pendulum"], "objective": "pg", "batch_size": 800, "minibatch_size": 800, "n_epochs": 1,
        "lam": 1.0, "lr_schedule": "constant",
    }),
})
"""Hyperparameters of the two Pendulum-v1 learners compared in the chapter."""


def _pendulum():
    import gymnasium

    return gymnasium.make("Pendulum-v1")


def curve_filename(algorithm: str, seed: int) -> str:
    """File name of one run's CSV log, e.g. ``pendulum_ppo_seed0.csv``."""
    return f"pendulum_{algorithm}_seed{seed}.csv"


def pendulum_learning_curves(out_dir: str | os.PathLike, timesteps: int = 200_000, seeds=(0, 1, 2),
                             algorithms=("ppo", "reinforce"), checkpoint_seed: int | None = 0,
                             progress: bool | None = None) -> dict[tuple[str, int], Path]:
    """Train each algorithm of :data:`PENDULUM_ALGORITHMS` with each seed; write CSV logs to ``out_dir``.

    With ``checkpoint_seed`` set, the PPO run of that seed also saves its final checkpoint as
    ``pendulum_ppo_seed{seed}.pt``. Returns ``{(algorithm, seed): csv path}``.
    """
    timesteps = as_count(timesteps, "timesteps")
    out = Path(out_dir)
    paths = {}
    for algo in algorithms:
        if algo not in PENDULUM_ALGORITHMS:
            raise ValueError(f"unknown algorithm {algo!r}; available: {sorted(PENDULUM_ALGORITHMS)}")
        for seed in seeds:
            with PPO(_pendulum, seed=int(seed), **PENDULUM_ALGORITHMS[algo]) as agent:
                path = out / curve_filename(algo, seed)
                ckpt = out / f"pendulum_ppo_seed{seed}.pt" if algo == "ppo" and seed == checkpoint_seed else None
                agent.learn(timesteps, log_csv=path, checkpoint_path=ckpt, checkpoint_every=None, progress=progress)
            paths[(algo, int(seed))] = path
    return paths


def read_log_csv(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """A CSV log written by :meth:`PPO.write_csv` as ``{column: float array}`` (empty cells are NaN)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"log {path} does not exist")
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"log {path} has no rows")
    return {k: np.array([float(r[k]) if r[k] not in ("", None) else np.nan for r in rows]) for k in rows[0]}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description="Pendulum-v1 learning curves of REINFORCE and PPO")
    parser.add_argument("--out", default="data/rl")
    parser.add_argument("--timesteps", type=int, default=200_000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--algorithms", nargs="+", default=["ppo", "reinforce"])
    args = parser.parse_args(argv)
    for (algo, seed), path in pendulum_learning_curves(args.out, args.timesteps, args.seeds, args.algorithms).items():
        final = read_log_csv(path)["ep_return_mean"][-1]
        print(f"{algo:>9} seed {seed}: final mean return (last 100 episodes) {final:8.1f} -> {path}")


if __name__ == "__main__":
    main()
