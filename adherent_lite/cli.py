"""``adherent-lite`` command line: quick access to the model, the chapter map and scenes.

Taught in ``book/00_preface.ipynb``.
"""

from __future__ import annotations

import argparse
import sys

from adherent_lite.budget import THESIS_TIMESTEPS


def _info(args) -> int:
    from adherent_lite.robots import icub

    robot = icub()
    print(f"model: {robot.urdf_path}")
    print(f"mass: {robot.mass:.3f} kg, joints: {robot.n_joints}")
    for name, joints in robot.groups.items():
        print(f"  {name:10s} ({len(joints):2d}): {', '.join(joints)}")
    for foot in ("left", "right"):
        r = robot.sole_rectangle(foot)
        print(f"  {r.frame}: x [{r.x_min:+.4f}, {r.x_max:+.4f}] y [{r.y_min:+.4f}, {r.y_max:+.4f}] z {r.z:+.4f} m")
    print(f"pybullet urdf: {robot.pybullet_urdf()}")
    return 0


def _chapters(args) -> int:
    from adherent_lite.chapters import CHAPTERS, available_chapters

    present = {c.notebook for c in available_chapters()}
    for c in CHAPTERS:
        status = "written" if c.notebook in present else "planned"
        print(f"{status:8s} {c.notebook:34s} {c.sections:14s} {c.title}")
    return 0


def _scene(args) -> int:
    from adherent_lite.robots import icub
    from adherent_lite.viz import robot_scene

    path = robot_scene(icub()).save(args.output)
    print(f"wrote {path}")
    return 0


def _train_push(args) -> int:
    from adherent_lite.envs.training import train_push_recovery
    from adherent_lite.rl.exploration import MAX_BETA

    overrides = {}
    if args.normalize_obs:
        overrides["normalize_obs"] = True
    if args.log_std_init is not None:
        overrides["log_std_init"] = args.log_std_init
    if args.resume and overrides:
        print("--normalize-obs and --log-std-init set up a new run; with --resume they are ignored", file=sys.stderr)
        overrides = {}
    if args.objective is not None:
        overrides["objective"] = args.objective
    if args.gae_lambda is not None:
        if not 0 <= args.gae_lambda <= 1:
            print(f"adherent-lite train-push: error: --gae-lambda must be in [0, 1]; got {args.gae_lambda}",
                  file=sys.stderr)
            return 2
        overrides["lam"] = args.gae_lambda
    if args.noise_beta is not None:
        if not 0 <= args.noise_beta <= MAX_BETA:
            print(f"adherent-lite train-push: error: --noise-beta must be in [0, {MAX_BETA:g}]; got {args.noise_beta}",
                  file=sys.stderr)
            return 2
        overrides["noise_beta"] = args.noise_beta
    warm_start = None if args.warm_start is None or args.resume else {"gain": args.warm_start}
    env_kwargs = {name: float(value) for name, value in (("episode_length", args.episode_length),
                                                          ("push_magnitude", args.push_magnitude),
                                                          ("reference_window", args.reference_window))
                  if value is not None}
    if args.exploration_std is not None:
        if not 0 < args.exploration_std < float("inf"):
            print("adherent-lite train-push: error: --exploration-std must be a finite number > 0; "
                  f"got {args.exploration_std}", file=sys.stderr)
            return 2
        overrides["exploration_std"] = args.exploration_std
    if env_kwargs:
        from adherent_lite.envs.config import PushRecoveryConfig

        try:
            PushRecoveryConfig(**env_kwargs)
        except ValueError as err:
            print(f"adherent-lite train-push: error: {err}", file=sys.stderr)
            return 2
        overrides["env_kwargs"] = env_kwargs
    if args.ray is not None:
        from adherent_lite.rl.cluster import check_address, require_ray

        try:
            check_address(args.ray)
            require_ray()
            if args.workers is None and args.ray != "local":
                raise ValueError(f"--workers is required with --ray {args.ray}")
        except (ValueError, ImportError) as err:
            print(f"adherent-lite train-push: error: {err}", file=sys.stderr)
            return 2
    elif args.workers is not None:
        print("adherent-lite train-push: error: --workers needs --ray (local, auto or ray://HOST:PORT)", file=sys.stderr)
        return 2
    try:
        ppo = train_push_recovery(args.out, total_timesteps=args.steps, n_envs=args.envs, seed=args.seed,
                                  resume=args.resume, curriculum=args.curriculum or None, warm_start=warm_start,
                                  ray_address=args.ray, n_workers=args.workers, **overrides)
    except ConnectionError as err:
        print(f"adherent-lite train-push: error: {err}", file=sys.stderr)
        return 2
    print(f"trained {ppo.num_timesteps:,} agent steps; policy and logs in {args.out}")
    ppo.close()
    return 0


# Subcommands whose own argparse lives next to the code they drive: (module, function, help).
DELEGATED = {
    "synth-mocap": ("adherent_lite.mocap.synth", "synth_mocap_main", "write the synthetic human-walking dataset (BVH)"),
    "retarget": ("adherent_lite.retarget", "retarget_main", "retarget a BVH / ADHERENT log onto iCub (IN OUT.npz)"),
    "train-mann": ("adherent_lite.mann.train", "train_mann_main", "train the MANN trajectory generator (thesis §5.5)"),
    "finetune-mann": ("adherent_lite.mann.rollout", "finetune_mann_main",
                      "fine-tune a MANN on its own joint-state rollouts (multi-step loss, ours)"),
    "search-recovery": ("adherent_lite.envs.recovery_grid", "search_recovery_main",
                        "search the simulator for recoveries from planar pushes (sampling MPC; a feasibility measurement)"),
    "search-standing": ("adherent_lite.envs.standing_search", "search_standing_main",
                        "search the pushless training episodes for a way to stand (sampling MPC; a feasibility measurement)"),
    "landing-table": ("adherent_lite.envs.landing", "landing_table_main",
                      "where the DCM starts against the feet in the standing test's episodes, and who stood them"),
    "record-recoveries": ("adherent_lite.envs.recovery_demos", "record_recoveries_main",
                          "save searched recoveries from random planar pushes as demonstrations (DIR of .npz)"),
}


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in DELEGATED:
        import importlib

        module, function, _ = DELEGATED[argv[0]]
        return int(getattr(importlib.import_module(module), function)(argv[1:]) or 0)
    parser = argparse.ArgumentParser(prog="adherent-lite", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("info", help="summary of the iCub v2.7 model").set_defaults(func=_info)
    sub.add_parser("chapters", help="the chapter map: each chapter written (notebook in book/) or planned").set_defaults(func=_chapters)
    scene = sub.add_parser("scene", help="write a static meshcat HTML scene of iCub")
    scene.add_argument("output", help="output .html path")
    scene.set_defaults(func=_scene)
    train = sub.add_parser("train-push", help="train the push-recovery policy with PPO (thesis §4.2.2)")
    train.add_argument("--out", required=True, help="output folder: progress.csv, checkpoint.pt, the exported policy")
    train.add_argument("--steps", type=int, default=THESIS_TIMESTEPS,
                       help=f"total agent steps (default {THESIS_TIMESTEPS:,}, the thesis run)")
    train.add_argument("--envs", type=int, default=None,
                       help="parallel environments (default: CPU count; with --ray: one per worker)")
    train.add_argument("--ray", default=None, metavar="ADDRESS",
                       help="collect on Ray actors: 'local' (a runtime on this machine), 'auto' (this machine's "
                            "cluster), 'ray://HOST:PORT' (Ray Client) or 'HOST:PORT'; needs adherent_lite[cluster]")
    train.add_argument("--workers", type=int, default=None,
                       help="Ray rollout workers, one CPU each (default with --ray local: CPU count)")
    train.add_argument("--seed", type=int, default=0)
    train.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.pt")
    train.add_argument("--curriculum", action="store_true",
                       help="adaptive curriculum on initial-state noise and push magnitude (ours, not the thesis')")
    train.add_argument("--objective", choices=("clip_kl", "clip"), default=None,
                       help="PPO objective (preset: clip_kl, the thesis' clip + adaptive KL); also on --resume")
    train.add_argument("--gae-lambda", type=float, default=None, metavar="LAMBDA",
                       help="GAE lambda (preset: 1, Table 4.3); also on --resume, where it stays in the checkpoint")
    train.add_argument("--noise-beta", type=float, default=None, metavar="BETA",
                       help="colored exploration noise, spectrum ~ f^-BETA (ours; default 0, the thesis' white "
                            "noise; 1 = pink); also on --resume, where it stays in the checkpoint")
    train.add_argument("--normalize-obs", action="store_true", help="running mean/std observation normalization")
    train.add_argument("--log-std-init", type=float, default=None,
                       help="initial log std of the Gaussian policy (preset: 0, i.e. 1 rad/s)")
    train.add_argument("--warm-start", type=float, default=None, metavar="GAIN",
                       help="behaviour-clone the actor onto a posture-return teacher of this gain (1/s) before PPO "
                            "(ours, not the thesis'; a new run only)")
    train.add_argument("--exploration-std", type=float, default=None, metavar="RAD_S",
                       help="set the policy's exploration std to RAD_S before training, also on --resume (ours; the "
                            "std stays learned)")
    train.add_argument("--episode-length", type=float, default=None, metavar="SECONDS",
                       help="truncate the training episodes after SECONDS (default 150, the thesis'; returns are "
                            "bootstrapped at truncation). Not stored in checkpoints: repeat it on --resume")
    train.add_argument("--push-magnitude", type=float, default=None, metavar="NEWTONS",
                       help="force of the random pushes (default 200 N, the thesis'; 0: no pushes). Not stored in "
                            "checkpoints: repeat it on --resume")
    train.add_argument("--reference-window", type=float, default=None, metavar="RAD",
                       help="keep the integrated joint references within RAD of the measured joints (ours, an "
                            "anti-windup; default: the thesis' pure integration). Not stored in checkpoints: repeat "
                            "it on --resume")
    train.set_defaults(func=_train_push)
    for name, (_, _, help_text) in DELEGATED.items():
        sub.add_parser(name, help=f"{help_text} (see adherent-lite {name} --help)", add_help=False)
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
