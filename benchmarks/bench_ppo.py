"""Our PPO vs stable-baselines3 PPO on gymnasium Pendulum-v1: same budget, hyperparameters and seeds.

Run:  python benchmarks/bench_ppo.py [--timesteps 100000] [--seeds 0 1 2] [--full]

Both trainers get the ``pendulum`` preset of ``adherent_lite.rl.PPO.PRESETS`` (4 envs, 4096-step
batches, minibatch 256, 10 epochs, Adam lr 1e-3 decaying linearly to 0, gamma 0.9, lambda 0.95, clip
0.2, 64-64 tanh actor and critic with orthogonal init, log-std 0, observation normalization, gradient
norm 0.5, normalized advantages). On the SB3 side this is ``n_steps = batch_size / n_envs``,
``batch_size = minibatch_size``, ``VecNormalize(norm_reward=False)``. Known differences: SB3 clips the
global gradient norm of actor + critic together, we clip each network's separately; SB3's linear
schedule is evaluated after each rollout, ours before.

Reported per seed and on average: the mean undiscounted return of the final deterministic policy
over the same 20 evaluation episodes (reset seeds 10_000...10_019), the wall time of ``learn`` and
the ratios ours / SB3 (wall time, and the process CPU time, which is less disturbed by other
load on a shared machine). Returns are negative, so a return ratio below 1 means ours is better; a
time ratio below 1 means ours is faster. Also printed: the first timestep at which our training
curve (mean return of the last 100 episodes) reached -250. Both run with ``torch.set_num_threads(1)``.
``--full`` runs 200 000 steps on seeds 0, 1, 2. SB3 is optional: without it only ours runs.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
import torch

from adherent_lite.rl import PPO

ENV_ID = "Pendulum-v1"
EVAL_SEEDS = range(10_000, 10_020)


def evaluate(act, normalize=lambda o: o) -> float:
    """Mean return of the deterministic policy ``act(normalized obs) -> action`` over EVAL_SEEDS."""
    env = gym.make(ENV_ID)
    returns = []
    for s in EVAL_SEEDS:
        obs, _ = env.reset(seed=s)
        total, done = 0.0, False
        while not done:
            obs, r, term, trunc, _ = env.step(act(normalize(obs)))
            total += float(r)
            done = term or trunc
        returns.append(total)
    env.close()
    return float(np.mean(returns))


def run_ours(cfg: dict, seed: int, timesteps: int) -> dict:
    ppo = PPO(lambda: gym.make(ENV_ID), seed=seed, **cfg)
    t0, c0 = time.perf_counter(), time.process_time()
    ppo.learn(timesteps, progress=False)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    ret = evaluate(lambda o: ppo.predict(o, deterministic=True))
    reached = next((r["timesteps"] for r in ppo.history if r["ep_return_mean"] >= -250.0), None)
    ppo.close()
    return {"return": ret, "wall": wall, "cpu": cpu, "reached_-250": reached}


def run_sb3(cfg: dict, seed: int, timesteps: int) -> dict:
    from stable_baselines3 import PPO as SB3PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    venv = make_vec_env(ENV_ID, n_envs=cfg["n_envs"], seed=seed)
    if cfg["normalize_obs"]:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=False, clip_obs=cfg["obs_clip"])
    lr = cfg["lr"]
    model = SB3PPO(
        "MlpPolicy", venv, seed=seed, device="cpu", verbose=0,
        n_steps=cfg["batch_size"] // cfg["n_envs"], batch_size=cfg["minibatch_size"], n_epochs=cfg["n_epochs"],
        learning_rate=(lambda progress: lr * progress) if cfg["lr_schedule"] == "linear" else lr,
        gamma=cfg["gamma"], gae_lambda=cfg["lam"], clip_range=cfg["clip"], ent_coef=cfg["ent_coef"],
        vf_coef=cfg["vf_coef"], max_grad_norm=cfg["max_grad_norm"], normalize_advantage=cfg["normalize_advantage"],
        policy_kwargs=dict(net_arch=dict(pi=list(cfg["hidden"]), vf=list(cfg["value_hidden"] or cfg["hidden"])),
                           activation_fn=torch.nn.Tanh, log_std_init=cfg["log_std_init"], ortho_init=True),
    )
    t0, c0 = time.perf_counter(), time.process_time()
    model.learn(timesteps, progress_bar=False)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    norm = venv.normalize_obs if cfg["normalize_obs"] else (lambda o: o)
    ret = evaluate(lambda o: model.predict(o, deterministic=True)[0], norm)
    venv.close()
    return {"return": ret, "wall": wall, "cpu": cpu}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=100_000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--full", action="store_true", help="200 000 steps on seeds 0 1 2")
    args = parser.parse_args(argv)
    if args.full:
        args.timesteps, args.seeds = 200_000, [0, 1, 2]
    torch.set_num_threads(1)
    cfg = {**PPO.DEFAULTS, **PPO.PRESETS["pendulum"]}
    if cfg["activation"] != "tanh":
        raise SystemExit("this benchmark maps only tanh networks onto SB3")
    try:
        import stable_baselines3

        sb3_version = stable_baselines3.__version__
    except ImportError:
        sb3_version = None
        print("stable-baselines3 is not installed: running only our PPO (pip install stable-baselines3 to compare)")
    print(f"{ENV_ID}, {args.timesteps} steps, seeds {args.seeds}, torch {torch.__version__}, SB3 {sb3_version}")
    print(f"{'seed':>4} {'ours return':>12} {'SB3 return':>11} {'ours s':>8} {'SB3 s':>8} {'ours cpu':>9} {'SB3 cpu':>8} "
          f"{'ours reached -250 at':>21}")
    ours, theirs = [], []
    for seed in args.seeds:
        o = run_ours(cfg, seed, args.timesteps)
        s = run_sb3(cfg, seed, args.timesteps) if sb3_version else dict.fromkeys(("return", "wall", "cpu"), float("nan"))
        ours.append(o)
        theirs.append(s)
        print(f"{seed:>4} {o['return']:>12.1f} {s['return']:>11.1f} {o['wall']:>8.1f} {s['wall']:>8.1f} "
              f"{o['cpu']:>9.1f} {s['cpu']:>8.1f} {str(o['reached_-250']):>21}", flush=True)
    r_o, r_s = np.mean([o["return"] for o in ours]), np.mean([s["return"] for s in theirs])
    w_o, w_s = np.mean([o["wall"] for o in ours]), np.mean([s["wall"] for s in theirs])
    c_o, c_s = np.mean([o["cpu"] for o in ours]), np.mean([s["cpu"] for s in theirs])
    print(f"mean {r_o:>12.1f} {r_s:>11.1f} {w_o:>8.1f} {w_s:>8.1f} {c_o:>9.1f} {c_s:>8.1f}")
    if sb3_version:
        print(f"return ratio ours/SB3 = {r_o / r_s:.3f} (negative returns: < 1 means ours is better); "
              f"return difference ours - SB3 = {r_o - r_s:+.1f}")
        print(f"time ratio ours/SB3 = {w_o / w_s:.3f} wall, {c_o / c_s:.3f} CPU (< 1 means ours is faster; on a "
              "shared machine the CPU-time ratio is the steadier one)")


if __name__ == "__main__":
    main()
