"""The MANN training set: retargeted, mirrored human walking at 60 Hz (thesis §5.2–5.3 and §5.5).

Taught in ``book/08_mann.ipynb``.

Sources
-------
- **Synthetic** (the bulk): the clips of ``adherent-lite synth-mocap`` with the structure of thesis
  Table 5.1 (forward 8.2, backward 9, side 9.45, diagonal 4.2 and mixed 30.48 minutes at
  ``scale=1``), made by :func:`adherent_lite.mocap.synth.generate_clip`. Each clip is cut into
  contiguous blocks of at least ``block_seconds`` (20 s); a seeded ``test_fraction`` (10 %) of each
  clip's blocks is the test split.
- **Real**: the CMU clips of ``data/mocap/cmu`` (:data:`REAL_CLIPS`, read by
  :func:`~adherent_lite.mocap.read_mocap_clip`). Four train (three forward walks, one start-walk-stop);
  five are held out whole as the human-likeness reference of thesis Fig. 5.12: two forward walks
  (subjects 07 and 02) and the three iClone basketball clips, whose legs give backward, sideways
  and turning gaits (their arms dribble: compare the legs only).

- **Crouched** (``crouching=True``): the Table 6.1 clips as well (crouched forward 3.8, backward 3.5,
  side 3.8, diagonal 1.6 and mixed 11.4 minutes at ``scale=1``, with crouch↔upright transitions
  while stepping; ``generate_clip(..., crouched=True)``), and every sample, upright or crouched,
  gets the head block of Eqs. (6.3.1)/(6.3.2) (161 inputs, 113 outputs). The per-row crouch level
  (``MannDataset.crouch``) gives the crouch button's targets (:meth:`MannDataset.head_targets`)
  and ``minutes_table`` the Table 6.1 analogue. **These crouched data are synthetic**: no real
  crouched clip is available (:mod:`adherent_lite.mocap.synth` documents how its crouch was checked).

Every clip is also mirrored (:func:`~adherent_lite.mocap.mirror_motion`, thesis §5.2.1) and the
mirror keeps its original's split, so no test motion appears mirrored in training. Each motion is
retargeted (:func:`~adherent_lite.retarget.retarget`, feasible base of Eq. 5.3.1), then turned into
features (:func:`~adherent_lite.mann.features.build_features`). Splits are contiguous segments, never
random frames: a sample is kept only when its whole feature window (−50 ... +61 frames) lies in
one split, so no test frame is seen in training through a window.

Build once, reuse
-----------------
Retargeted trajectories are cached per clip in ``cache_dir("mann", "trajectories")`` (an
interrupted build resumes), the features in ``cache_dir("mann")/dataset_seed<seed>_scale<scale>.npz``::

    from adherent_lite.mann.dataset import build_dataset
    ds = build_dataset()                        # the full set: 435 246 samples, 41 034 test (below)
    ds = build_dataset(scale=0.05)              # a small one for the notebook's default mode
    X_train, Y_train = ds.split("train")
    x_mean, x_std, y_mean, y_std = ds.statistics()   # z-score statistics of the train split only
    ds.minutes_table()                          # the Table 5.1 analogue
    ds.trajectory("cmu_07_01_walk_daz")         # a held-out retargeted clip (RetargetedTrajectory)

or from a shell: ``python -m adherent_lite.mann.dataset --scale 1.0 --seed 0``. Measured here (2 cores
shared with other jobs, ``nice -n 10``): the first full build took 16.4 min of wall time, 5.8 min of
CPU (retargeting 2 × 61.7 min of motion, 440 k frames), peak memory 2.4 GB; the cache holds 260 MB
of trajectories and a 425 MB feature file, which then loads in 3 s. The crouching dataset
(``build_dataset(crouching=True)``: 61.7 min upright, 24.1 min crouched and 0.6 min real before
mirroring; 604 992 samples, 57 100 test), once the upright trajectories were cached, took 3.2 min
of wall time (2.3 min CPU, retargeting the crouched clips), peak memory 3.7 GB; its feature file is
680 MB. Its head targets: upright h = (−0.022, 0.855) m, crouched − upright = (−0.115, −0.155) m
(thesis Table 6.4: −0.1147, −0.1500), measured on the quarter-size build.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from adherent_lite.checks import as_count, as_positive, as_real, as_rng
from adherent_lite.mann.sources import dataset_motions, retargeted_pair

FORMAT_VERSION = 1
SPLITS = ("train", "test")
BLOCK_SECONDS = 20.0
TEST_FRACTION = 0.1
REAL_CLIPS = (  # (file stem in data/mocap/cmu, category, split)
    ("cmu_07_02_walk_daz", "forward", "train"),
    ("cmu_07_04_slow_walk_daz", "forward", "train"),
    ("cmu_08_01_walk_daz", "forward", "train"),
    ("cmu_131_01_start_walk_stop", "start-walk-stop", "train"),
    ("cmu_07_01_walk_daz", "forward", "test"),
    ("cmu_02_01_walk_daz", "forward", "test"),
    ("cmu_06_06_backward_dribble_iclone", "backward", "test"),
    ("cmu_06_08_sideways_dribble_iclone", "side", "test"),
    ("cmu_06_10_dribble_90deg_left_turns_iclone", "turning", "test"),
)
"""The real CMU clips of the dataset: train, or held out whole (``"test"``)."""


@dataclass(frozen=True)
class ClipInfo:
    """One retargeted motion of the dataset (a clip or its mirror)."""

    name: str           # cache key: trajectory file stem
    source: str         # "synthetic" or "cmu"
    category: str       # Table 5.1 motion kind (forward, backward, side, diagonal, mixed, ...)
    mirrored: bool
    frames: int         # 60 Hz frames of the retargeted motion
    stops: int          # stops after walking (synthetic clips; 0 when unknown)
    crouched: bool = False  # a Table 6.1 clip (crouched walking and transitions)
    transitions: int = 0    # crouch↔upright transitions while stepping (Table 6.1)


@dataclass
class MannDataset:
    """Features of all clips, stacked: row k is frame ``frame[k]`` of clip ``clips[clip[k]]``.

    ``X`` (M, 137) and ``Y`` (M, 101) are float32 and unnormalized (Eqs. 5.4.1/5.4.2); ``test`` (M,)
    marks the test split; ``block`` (M,) numbers the contiguous segment of each row within its clip.
    The crouching dataset (``build_dataset(crouching=True)``) has X (M, 161) and Y (M, 113) with the
    head block (Eqs. 6.3.1/6.3.2, :data:`~adherent_lite.mann.features.HEAD_LAYOUT`) and ``crouch``
    (M,), the crouch level of each row's frame (0 upright, up to 1; None in the upright dataset).
    """

    X: np.ndarray
    Y: np.ndarray
    clip: np.ndarray
    frame: np.ndarray
    block: np.ndarray
    test: np.ndarray
    clips: tuple[ClipInfo, ...]
    settings: dict
    crouch: np.ndarray | None = None

    def mask(self, split: str | None = None, source: str | None = None, category: str | None = None,
             mirrored: bool | None = None) -> np.ndarray:
        """(M,) rows of a split (``"train"``/``"test"``) and/or clip ``source``/``category``/``mirrored``."""
        keep = np.ones(len(self.X), bool)
        if split is not None:
            if split not in SPLITS:
                raise ValueError(f"split must be one of {SPLITS}; got {split!r}")
            keep &= self.test == (split == "test")
        for key, value in (("source", source), ("category", category), ("mirrored", mirrored)):
            if value is not None:
                keep &= np.array([getattr(c, key) == value for c in self.clips])[self.clip]
        return keep

    def split(self, name: str, **kwargs) -> tuple[np.ndarray, np.ndarray]:
        """(X, Y) of split ``name``, optionally of one ``source``/``category``/``mirrored`` (see :meth:`mask`)."""
        m = self.mask(name, **kwargs)
        return self.X[m], self.Y[m]

    def statistics(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(x_mean, x_std, y_mean, y_std), float64, of the **train split only** (population std).

        The z-score normalization of thesis §5.5; constant features (the current point of P and D)
        have std 0: the model floors it (``MANN.set_normalization``).
        """
        X, Y = (a.astype(np.float64) for a in self.split("train"))
        return X.mean(0), X.std(0), Y.mean(0), Y.std(0)

    def minutes_table(self) -> list[dict]:
        """The Table 5.1 (and 6.1) analogue: per source, category and crouched or not, minutes and
        datapoints (60 Hz frames, before mirroring), stops, transitions, and the train/test samples
        (mirrors included)."""
        rows = {}
        for k, c in enumerate(self.clips):
            row = rows.setdefault((c.source, c.category, c.crouched), {
                "source": c.source, "category": c.category, "crouched": c.crouched, "minutes": 0.0, "datapoints": 0,
                "stops": 0, "transitions": 0, "train_samples": 0, "test_samples": 0})
            if not c.mirrored:
                row["minutes"] += c.frames / 3600.0
                row["datapoints"] += c.frames
                row["stops"] += c.stops
                row["transitions"] += c.transitions
            in_clip = self.clip == k
            row["test_samples"] += int(np.sum(in_clip & self.test))
            row["train_samples"] += int(np.sum(in_clip & ~self.test))
        return list(rows.values())

    def head_targets(self, walking_speed: float = 0.1) -> dict:
        """The crouch button's targets (thesis §6.3.2): mean current h = [ᴮx_hˣ, ᴵx_hᶻ] of the train
        split's walking rows (current base speed above ``walking_speed`` m/s), upright (crouch level
        ≤ 0.5) and crouched (> 0.5); ``"difference"`` = crouched − upright (Table 6.4, left, with the
        other sign). Only for the crouching dataset."""
        from adherent_lite.mann.features import CURRENT, HEAD_LAYOUT

        if self.crouch is None:
            raise ValueError("head_targets needs the crouching dataset: build_dataset(..., crouching=True)")
        walking_speed = as_real(walking_speed, "walking_speed", low=0.0)
        X = self.X.astype(np.float64)
        speed = np.hypot(*HEAD_LAYOUT.points(X[:, HEAD_LAYOUT.x["V"]])[:, CURRENT].T)
        h = HEAD_LAYOUT.points(X[:, HEAD_LAYOUT.x["H"]])[:, CURRENT]
        rows = ~self.test & (speed > walking_speed)
        out = {"upright": h[rows & (self.crouch <= 0.5)].mean(0), "crouched": h[rows & (self.crouch > 0.5)].mean(0)}
        out["difference"] = out["crouched"] - out["upright"]
        return out

    def trajectory(self, name: str):
        """The cached retargeted trajectory of clip ``name`` (a :class:`ClipInfo` name)."""
        from adherent_lite.retarget.trajectory import RetargetedTrajectory

        if name not in {c.name for c in self.clips}:
            raise ValueError(f"no clip {name!r} in the dataset; clips: {[c.name for c in self.clips][:6]}...")
        return RetargetedTrajectory.load(Path(self.settings["trajectory_dir"]) / f"{name}.npz")

    def save(self, path: str | os.PathLike) -> Path:
        """Write an ``.npz`` (atomically: a partly written file never replaces a good one)."""
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp.npz")
        extra = {} if self.crouch is None else {"crouch": self.crouch}
        np.savez(tmp, X=self.X, Y=self.Y, clip=self.clip, frame=self.frame, block=self.block, test=self.test,
                 clips=json.dumps([asdict(c) for c in self.clips]), settings=json.dumps(self.settings),
                 format_version=FORMAT_VERSION, **extra)
        os.replace(tmp, path)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> MannDataset:
        with np.load(Path(path), allow_pickle=False) as data:
            if "format_version" not in data or int(data["format_version"]) != FORMAT_VERSION:
                raise ValueError(f"{path} is not a MannDataset file of format {FORMAT_VERSION}")
            arrays = {k: data[k] for k in ("X", "Y", "clip", "frame", "block", "test", "crouch") if k in data}
            clips = tuple(ClipInfo(**c) for c in json.loads(str(data["clips"])))
            settings = json.loads(str(data["settings"]))
        return cls(**arrays, clips=clips, settings=settings)


# -------------------------------------------------------------------------------------------------
# building
# -------------------------------------------------------------------------------------------------


def _block_split(n_frames: int, block_frames: int, test_fraction: float, rng) -> tuple[np.ndarray, np.ndarray]:
    """(block index, test flag) per frame: ⌊N / block⌋ equal contiguous blocks, a ``test_fraction`` of
    them (at least one when there are two or more) test."""
    n_blocks = max(1, n_frames // block_frames)
    block = np.minimum(np.arange(n_frames) * n_blocks // n_frames, n_blocks - 1)
    n_test = max(1, int(round(test_fraction * n_blocks))) if n_blocks > 1 and test_fraction > 0 else 0
    test_blocks = rng.choice(n_blocks, size=n_test, replace=False) if n_test else np.array([], int)
    return block, np.isin(block, test_blocks)


def _samples(traj, block: np.ndarray, test: np.ndarray, robot, head: bool):
    """Features of the frames whose whole window stays in one split (module docstring)."""
    from adherent_lite.mann.features import WINDOW_OFFSETS, build_features, feature_frames

    X, Y = build_features(traj, robot, head=head)
    frames = feature_frames(traj.n_frames)
    changes = np.concatenate([[0], np.cumsum(test[1:] != test[:-1])])
    keep = changes[frames + WINDOW_OFFSETS[0]] == changes[frames + WINDOW_OFFSETS[-1] + 1]
    return X[keep], Y[keep], frames[keep]


def build_dataset(seed: int = 0, scale: float = 1.0, *, crouching: bool = False, real: bool = True,
                  block_seconds: float = BLOCK_SECONDS, test_fraction: float = TEST_FRACTION, cache: bool = True,
                  progress: bool | None = None, rebuild: bool = False) -> MannDataset:
    """The MANN dataset (module docstring), loaded from the cache when it was built before.

    ``seed`` draws the synthetic clips and the test blocks; ``scale`` is the fraction of the Table
    5.1 durations (each clip at least 6 s); ``crouching`` adds the Table 6.1 clips (crouched walking with transitions,
    same ``scale``) and the head block of Eqs. (6.3.1)/(6.3.2) to every sample (X 161, Y 113);
    ``real`` adds the CMU clips; ``block_seconds`` (≥ 10) and ``test_fraction`` shape the split.
    ``cache=False`` neither reads nor writes the feature file (trajectories are still cached);
    ``rebuild`` ignores a cached feature file. ``progress`` shows tqdm bars (None: only on a
    terminal or notebook).
    """
    from tqdm import tqdm

    from adherent_lite.budget import cache_dir
    from adherent_lite.mocap.synth import VERSION as SYNTH_VERSION
    from adherent_lite.robots import icub

    seed = as_count(seed, "seed", minimum=0)
    if not isinstance(crouching, (bool, np.bool_)):
        raise TypeError(f"crouching must be True or False; got {crouching!r}")
    scale = as_positive(scale, "scale")
    block_seconds = as_real(block_seconds, "block_seconds", low=10.0)
    test_fraction = as_real(test_fraction, "test_fraction", low=0.0, high=0.5)
    tag = (f"dataset{'_crouching' if crouching else ''}_synth{SYNTH_VERSION}_seed{seed}_scale{scale:g}"
           f"{'' if real else '_synthetic'}_b{block_seconds:g}_t{test_fraction:g}")
    path = cache_dir("mann", f"{tag}.npz")
    if cache and not rebuild and path.is_file():
        try:
            return MannDataset.load(path)
        except ValueError:
            pass  # another format: rebuild
    directory = cache_dir("mann", "trajectories")
    directory.mkdir(parents=True, exist_ok=True)
    robot, rng = icub(), as_rng(seed)
    parts, clips = [], []
    start = time.perf_counter()
    sources = dataset_motions(seed, scale, REAL_CLIPS if real else (), crouching=crouching)
    for src in tqdm(sources, desc="MANN dataset", unit="clip", disable=None if progress is None else not progress):
        original, mirror, facts = retargeted_pair(src, directory, robot, progress)
        if src.split is None:
            block, test = _block_split(original.n_frames, int(block_seconds * 60), test_fraction, rng)
        else:  # a real clip: whole, in its split
            block, test = np.zeros(original.n_frames, int), np.full(original.n_frames, src.split == "test")
        level = np.asarray(facts["crouch"], dtype=np.float32)
        for traj, mirrored in ((original, False), (mirror, True)):
            X, Y, frames = _samples(traj, block, test, robot, head=crouching)
            parts.append((X, Y, np.full(len(X), len(clips)), frames, block[frames], test[frames], level[frames]))
            clips.append(ClipInfo(src.name + ("_mirror" if mirrored else ""), src.source, src.category, mirrored,
                                  traj.n_frames, facts["stops"], src.crouched, facts["transitions"]))
    X, Y, clip, frame, blk, tst, crouch = (np.concatenate(a) for a in zip(*parts))
    settings = {"seed": seed, "scale": scale, "crouching": bool(crouching), "real": real,
                "block_seconds": block_seconds, "test_fraction": test_fraction, "trajectory_dir": str(directory),
                "build_seconds": round(time.perf_counter() - start, 1)}
    ds = MannDataset(X.astype(np.float32), Y.astype(np.float32), clip, frame, blk, tst, tuple(clips), settings,
                     crouch if crouching else None)
    if cache:
        ds.save(path)
    return ds


def main(argv=None) -> int:
    """``python -m adherent_lite.mann.dataset``: build (or load) the MANN dataset and print its table."""
    parser = argparse.ArgumentParser(prog="python -m adherent_lite.mann.dataset", description=main.__doc__)
    parser.add_argument("--seed", type=int, default=0, help="synthetic clips and test blocks (default 0)")
    parser.add_argument("--scale", type=float, default=1.0, help="fraction of the Table 5.1/6.1 durations (default 1)")
    parser.add_argument("--crouching", action="store_true", help="add the Table 6.1 crouched clips and head features")
    parser.add_argument("--no-real", action="store_true", help="synthetic clips only")
    parser.add_argument("--rebuild", action="store_true", help="recompute the features even if cached")
    args = parser.parse_args(argv)
    ds = build_dataset(args.seed, args.scale, crouching=args.crouching, real=not args.no_real, rebuild=args.rebuild,
                       progress=True)
    print(f"{'source':10s} {'category':16s} {'crouched':8s} {'min':>6s} {'frames':>7s} {'stops':>5s} {'trans':>5s} "
          f"{'train':>7s} {'test':>6s}")
    for r in ds.minutes_table():
        print(f"{r['source']:10s} {r['category']:16s} {str(r['crouched']):8s} {r['minutes']:6.2f} {r['datapoints']:7d} "
              f"{r['stops']:5d} {r['transitions']:5d} {r['train_samples']:7d} {r['test_samples']:6d}")
    print(f"{len(ds.X)} samples ({int(ds.test.sum())} test); built in {ds.settings['build_seconds']} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
