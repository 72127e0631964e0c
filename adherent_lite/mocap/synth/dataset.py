"""The synthetic dataset: clips of thesis Tables 5.1/6.1 size, their summary table, and the CLI.

Taught in ``book/07_mocap_and_retargeting.ipynb``. :func:`generate_clip` runs the three steps of
:mod:`adherent_lite.mocap.synth` for one seeded clip; :func:`generate_dataset` writes one BVH
(+ JSON sidecar of gait facts) per row of Tables 5.1 and 6.1; ``adherent-lite synth-mocap``
(:func:`synth_mocap_main`) does it from the command line.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np

from adherent_lite.checks import as_choice, as_count, as_positive
from adherent_lite.mocap.synth.commands import FPS, KINDS, joystick_commands
from adherent_lite.mocap.synth.pose import SynthClip, synthesize

TABLE_5_1_MINUTES = {"forward": 8.2, "backward": 9.0, "side": 9.45, "diagonal": 4.2, "mixed": 30.48}
"""Durations of the thesis dataset (Table 5.1), minutes, before mirroring."""
TABLE_6_1_MINUTES = {"forward": 3.8, "backward": 3.5, "side": 3.8, "diagonal": 1.6, "mixed": 11.4}
"""Durations of the crouching dataset (Table 6.1), minutes, before mirroring."""
MIN_CLIP_SECONDS = 6.0
"""Shortest clip of a scaled-down dataset, s: room for the standing start and end and a few steps."""


def generate_clip(kind: str = "mixed", duration: float = 20.0, seed: int = 0, crouched: bool = False,
                  height: float = 1.75, fps: int = FPS) -> SynthClip:
    """One synthetic clip of ``kind`` (one of :data:`KINDS`), ``duration`` seconds at ``fps``.

    ``crouched=True`` adds crouched walking and crouch↔upright transitions (thesis Table 6.1).
    Deterministic for a seed.
    """
    seed = as_count(seed, "seed", minimum=0)
    rng = np.random.default_rng([seed, KINDS.index(as_choice(kind, "kind", KINDS)), int(crouched)])
    commands = joystick_commands(kind, duration, rng, fps=fps, crouch=crouched)
    return synthesize(commands, rng, height=height, kind=kind, crouched=crouched, seed=seed)


VERSION = 3
"""Version of the clips a seed makes: raised whenever a change to the generator changes them (2:
longer stops, so that the MANN sees standing still, and the hips further back in a crouch, so that
iCub's ankles stay off their limit more often; 3: the hips further back still in a crouch, the
upright clips unchanged). Caches built from the clips (the synthetic
BVH directory, the retargeted trajectories and the MANN feature files) carry it in their names, so
that a new version never reads an old cache."""


def dataset_plan(scale: float = 1.0, crouching: bool = True) -> list[tuple[str, bool, float]]:
    """(kind, crouched, seconds) of each clip of the dataset: Table 5.1 (and 6.1) durations × ``scale``."""
    scale = as_positive(scale, "scale")
    plan = [(kind, False, max(MIN_CLIP_SECONDS, 60.0 * m * scale)) for kind, m in TABLE_5_1_MINUTES.items()]
    if crouching:
        plan += [(kind, True, max(MIN_CLIP_SECONDS, 60.0 * m * scale)) for kind, m in TABLE_6_1_MINUTES.items()]
    return plan


def default_dataset_dir(seed: int = 0) -> Path:
    """Where ``adherent-lite synth-mocap`` writes the dataset by default (a cache directory)."""
    from adherent_lite.budget import cache_dir

    return cache_dir("mocap", f"synthetic_v{VERSION}_seed{int(seed)}")


def generate_dataset(out_dir: str | os.PathLike | None = None, seed: int = 0, scale: float = 1.0,
                     crouching: bool = True, progress: bool | None = None) -> list[Path]:
    """Write the synthetic dataset (one BVH + JSON sidecar per row of Tables 5.1/6.1) to ``out_dir``.

    ``scale`` shrinks every duration (1.0 = the thesis sizes, about 85 minutes in all). Returns the
    BVH paths. Deterministic for a seed.
    """
    from tqdm import tqdm

    out = Path(out_dir) if out_dir is not None else default_dataset_dir(seed)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for kind, crouched, seconds in tqdm(dataset_plan(scale, crouching), desc="synthetic mocap",
                                        disable=None if progress is None else not progress):
        clip = generate_clip(kind, seconds, seed=seed, crouched=crouched)
        paths.append(clip.save(out / f"{'crouch_' if crouched else ''}{kind}.bvh"))
    return paths


def dataset_summary(items) -> list[dict]:
    """Rows of the Table 5.1/6.1 analogue from clips or from saved BVH paths (read their sidecars)."""
    rows = []
    for item in items:
        if isinstance(item, SynthClip):
            rows.append(item.summary())
        else:
            sidecar = Path(item).with_suffix(".json")
            if not sidecar.is_file():
                raise FileNotFoundError(f"{sidecar} not found (written by SynthClip.save)")
            facts = json.loads(sidecar.read_text())
            rows.append({k: v for k, v in facts.items() if k not in ("footsteps", "kind", "crouched", "seed")})
    return rows


def synth_mocap_main(argv=None) -> int:
    """``adherent-lite synth-mocap``: write the synthetic dataset (BVH at 60 Hz) and print its table."""
    parser = argparse.ArgumentParser(prog="adherent-lite synth-mocap", description=synth_mocap_main.__doc__)
    parser.add_argument("--out", default=None, help="output folder (default: the cache directory "
                                                    "~/.cache/adherent_lite/mocap/synthetic_v<VERSION>_seed<SEED>)")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--scale", type=float, default=1.0,
                        help="fraction of the thesis durations of Tables 5.1/6.1 (default 1.0, ~85 min)")
    parser.add_argument("--no-crouching", action="store_true", help="skip the Table 6.1 crouching clips")
    parser.add_argument("--clip", default=None, metavar="KIND",
                        help=f"write a single clip of this kind ({', '.join(KINDS)}) to --out (a .bvh path)")
    parser.add_argument("--duration", type=float, default=20.0, help="seconds, with --clip (default 20)")
    parser.add_argument("--crouched", action="store_true", help="with --clip: a crouching clip")
    args = parser.parse_args(argv)
    if args.clip is not None:
        if args.out is None or not args.out.endswith(".bvh"):
            parser.error("--clip needs --out PATH.bvh")
        clip = generate_clip(args.clip, args.duration, seed=args.seed, crouched=args.crouched)
        print(f"wrote {clip.save(args.out)} ({clip.motion.n_frames} frames)")
        return 0
    paths = generate_dataset(args.out, seed=args.seed, scale=args.scale, crouching=not args.no_crouching)
    print(f"{'file':24s} {'min':>6s} {'frames':>7s} {'stops':>5s} {'trans':>5s}")
    for path, row in zip(paths, dataset_summary(paths)):
        print(f"{path.name:24s} {row['duration_min']:6.2f} {row['datapoints']:7d} {row['stops']:5d} {row['transitions']:5d}")
    return 0
