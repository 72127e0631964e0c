"""The motions of the MANN dataset and their retargeting cache (thesis §5.2–5.3 and §6.3.1).

Taught in ``book/08_mann.ipynb`` (planned; ``adherent-lite chapters`` lists the chapters written so far).

:func:`dataset_motions` lists the clips :func:`adherent_lite.mann.dataset.build_dataset` uses: the
synthetic clips of thesis Table 5.1 (upright) and, for the crouching dataset, of Table 6.1
(crouched walking with crouch↔upright transitions), all from
:func:`adherent_lite.mocap.synth.generate_clip`, plus the real CMU clips. :func:`retargeted_pair`
retargets one motion and its mirror (thesis §5.2.1) onto the robot, or reads them from the cache,
together with the facts the tables need (stops, transitions, per-frame crouch level).
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class MotionSource:
    """One motion of the dataset, before mirroring and retargeting.

    ``make()`` returns ``(motion, facts)``: the :class:`~adherent_lite.mocap.HumanMotion` and a dict
    with ``stops``, ``transitions`` (crouch↔upright while stepping) and ``crouch`` (per-frame crouch
    level in [0, 1], a list; all 0 for upright and real clips). ``split`` is None for clips cut into
    blocks, else the split a real clip is held in whole.
    """

    name: str
    source: str
    category: str
    crouched: bool
    split: str | None
    make: Callable


def dataset_motions(seed: int, scale: float, real_clips=(), crouching: bool = False) -> list[MotionSource]:
    """Every motion of the dataset: Table 5.1 clips (and Table 6.1 ones with ``crouching``) × ``scale``,
    then ``real_clips``, (file stem in ``data/mocap/cmu``, category, split) triples."""
    from adherent_lite.budget import data_path
    from adherent_lite.mocap.clips import read_mocap_clip
    from adherent_lite.mocap.synth import VERSION, dataset_plan, generate_clip

    def synthetic(kind, seconds, crouched):
        clip = generate_clip(kind, seconds, seed=seed, crouched=crouched)
        return clip.motion, {"stops": clip.n_stops, "transitions": clip.n_transitions,
                             "crouch": np.round(clip.commands.crouch, 4).tolist()}

    def real_clip(path):
        motion = read_mocap_clip(path)
        return motion, {"stops": 0, "transitions": 0, "crouch": [0.0] * motion.n_frames}

    out = []
    for kind, crouched, seconds in dataset_plan(scale, crouching=crouching):
        name = f"synthetic_v{VERSION}_{'crouch_' if crouched else ''}{kind}_seed{seed}_{seconds:.0f}s"
        out.append(MotionSource(name, "synthetic", kind, crouched, None,
                                lambda k=kind, s=seconds, c=crouched: synthetic(k, s, c)))
    for stem, category, split in real_clips:
        out.append(MotionSource(stem, "cmu", category, False, split,
                                lambda p=data_path("mocap", "cmu", f"{stem}.bvh.gz"): real_clip(p)))
    return out


def motion_digest(motion) -> str:
    """SHA-256 of a motion's timestamps, segment positions and orientations: what the cache of its
    retargeting is keyed on, so that a changed generator (or file) is never read from a stale cache."""
    h = hashlib.sha256()
    for a in (motion.t, motion.positions, motion.orientations):
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()


def retargeted_pair(source: MotionSource, directory: Path, robot, progress=None):
    """(trajectory, mirrored trajectory, facts) of ``source``, from the cache or retargeted now (and cached).

    Cache files in ``directory``: ``<name>.npz``, ``<name>_mirror.npz`` and ``<name>.json`` (the
    facts and the :func:`motion_digest` of the motion they were retargeted from). The motion is made
    every time (seconds, against about a minute to retarget a long clip); the cache is used only when
    its digest matches.
    """
    from adherent_lite.mocap import mirror_motion
    from adherent_lite.retarget import retarget
    from adherent_lite.retarget.trajectory import RetargetedTrajectory

    paths = [directory / f"{source.name}.npz", directory / f"{source.name}_mirror.npz"]
    meta = directory / f"{source.name}.json"
    motion, facts = source.make()
    digest = motion_digest(motion)
    if all(p.is_file() for p in paths) and meta.is_file():
        cached = json.loads(meta.read_text())
        if cached.get("digest") == digest:
            return (*[RetargetedTrajectory.load(p) for p in paths], cached)
    out = []
    for m, path in zip((motion, mirror_motion(motion)), paths):
        traj = retarget(m, robot, progress=progress)
        tmp = traj.save(path.with_name(path.stem + ".tmp.npz"))
        os.replace(tmp, path)
        out.append(traj)
    facts = {**facts, "source": motion.source, "digest": digest}
    meta.write_text(json.dumps(facts))
    return (*out, facts)
