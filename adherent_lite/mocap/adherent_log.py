"""Reader (and writer) for the ADHERENT dataset's YARP log format (thesis §5.2; taught in ``book/07_mocap_and_retargeting.ipynb``).

The ADHERENT dataset (Zenodo record 6201915) stores the Xsens suit stream as a YARP data-dumper
log: one line per frame, ``<counter> <timestamp> <bottle>``, where the bottle holds, for every
virtual link of the suit, its name ``"XsensSuit::vLink::<Segment>"`` as a map key and then again
inside the sensor entry, followed by a status and the link's kinematics: orientation quaternion
(w, x, y, z), position (x, y, z), then velocities and accelerations. Spherical-joint entries
(``XsensSuit::vSJoint::``) come after the links and are ignored. Segment names are Xsens MVN's
(``Pelvis``, ``T8``, ``LeftUpperLeg``...), orientations are world ones (Z up), and in the N-pose
every segment frame is aligned with the world, which is why no skeleton is needed for WBGR.

The layout is inferred from the parser of the original ADHERENT code (which splits each line on
``XsensSuit::vLink::``, keeps every second chunk and reads quaternion then position after the name
and a status field); :func:`read_adherent_log` accepts both flat and parenthesised entries.

To use the real data: download and unzip the dataset from https://zenodo.org/record/6201915, then
``adherent_dataset_files("<unzipped>/datasets")`` lists the mocap logs and each one is read with
``read_adherent_log(path)``; the rest of the pipeline (``retarget(motion, icub())``) is unchanged.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from adherent_lite.mocap.motion import HumanMotion
from adherent_lite.mocap.segments import WBGR_SEGMENTS

LINK_TAG = "XsensSuit::vLink::"
JOINT_TAG = "XsensSuit::vSJoint::"
_TOKEN = re.compile(r"[()\"]")


def _quat_wxyz_to_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def _matrix_to_quat_wxyz(R: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    xyzw = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_quat()
    return np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1).reshape(R.shape[:-2] + (4,))


def _parse_line(line: str, lineno: int, path, wanted: set[str]) -> tuple[float, dict]:
    head = line.split(LINK_TAG, 1)[0].split()
    if len(head) < 2:
        raise ValueError(f"{path}:{lineno}: expected '<counter> <timestamp> ...' before the first {LINK_TAG}")
    try:
        timestamp = float(head[1])
    except ValueError:
        raise ValueError(f"{path}:{lineno}: timestamp must be a number; got {head[1]!r}") from None
    body = line.split(JOINT_TAG, 1)[0]
    links = {}
    for chunk in body.split(LINK_TAG)[1:]:
        tokens = _TOKEN.sub(" ", chunk).split()
        if len(tokens) < 2:  # the map key (name only): its data follow the second occurrence
            continue
        name = tokens[0]
        if name not in wanted:
            continue
        n = 7 if name == "Pelvis" else 4
        fields = tokens[2:2 + n]
        try:
            values = np.array([float(v) for v in fields])
        except ValueError:
            bad = next(v for v in fields if not _is_number(v))
            raise ValueError(f"{path}:{lineno}: non-numeric value {bad!r} in link {name!r}") from None
        if values.size < n:
            raise ValueError(f"{path}:{lineno}: link {name!r} has {values.size} numbers after its status; "
                             f"expected {n} (quaternion w x y z{' then position x y z' if n == 7 else ''})")
        if not np.all(np.isfinite(values)):
            raise ValueError(f"{path}:{lineno}: non-finite value in link {name!r}")
        norm = float(np.linalg.norm(values[:4]))
        if abs(norm - 1.0) > 1e-2:
            raise ValueError(f"{path}:{lineno}: link {name!r} quaternion has norm {norm:.4g}; expected 1")
        values[:4] /= norm
        links[name] = values
    return timestamp, links


def _is_number(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


def read_adherent_log(path: str | os.PathLike, segments=WBGR_SEGMENTS) -> HumanMotion:
    """Read an ADHERENT/Xsens YARP log into a :class:`HumanMotion` with the given Xsens segments.

    Orientations come from the (w, x, y, z) quaternions; only the ``Pelvis`` has a position (the
    other positions are NaN, and so are the skeleton offsets). As in the original pipeline, empty
    lines and frames missing one of ``segments`` are skipped (their count is in
    ``motion.metadata["skipped_frames"]``), as are frames whose timestamp does not increase.
    Malformed entries raise ValueError naming the line. ``t`` starts at 0; the first absolute
    timestamp is ``metadata["t0"]``.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"ADHERENT log {path} not found")
    segments = tuple(segments)
    if "Pelvis" not in segments:
        raise ValueError("segments must include 'Pelvis' (it carries the base position)")
    wanted = set(segments)
    times, frames, skipped = [], [], 0
    with open(path, errors="replace") as fh:
        for lineno, line in enumerate(fh, start=1):
            if len(line.strip()) <= 1:
                continue
            if LINK_TAG not in line:
                raise ValueError(f"{path}:{lineno}: no {LINK_TAG} entry on this line")
            timestamp, links = _parse_line(line, lineno, path, wanted)
            if len(links) != len(wanted) or (times and timestamp <= times[-1]):
                skipped += 1
                continue
            times.append(timestamp)
            frames.append(links)
    if not frames:
        raise ValueError(f"{path}: no complete frame with all of {list(segments)}")
    N, J = len(frames), len(segments)
    quats = np.array([[f[s][:4] for s in segments] for f in frames])
    positions = np.full((N, J, 3), np.nan)
    positions[:, segments.index("Pelvis")] = [f["Pelvis"][4:7] for f in frames]
    t = np.asarray(times) - times[0]
    return HumanMotion(t=t, names=segments, parents=np.full(J, -1), positions=positions,
                       orientations=_quat_wxyz_to_matrix(quats), source=str(path),
                       metadata={"format": "adherent_log", "t0": times[0], "skipped_frames": skipped})


def write_adherent_log(path: str | os.PathLike, motion: HumanMotion, segments=WBGR_SEGMENTS,
                       t0: float = 1_600_000_000.0) -> Path:
    """Write the given segments of ``motion`` in the log layout read by :func:`read_adherent_log`.

    The project uses it to make test files; velocities and accelerations are written as zeros and
    two spherical-joint entries close each line, as in the real logs.
    """
    segments = tuple(segments)
    idx = [motion.index(s) for s in segments]
    quats = _matrix_to_quat_wxyz(motion.orientations[:, idx])
    pelvis = motion.position("Pelvis")
    zeros = " ".join(["0.0"] * 12)
    lines = []
    for k in range(motion.n_frames):
        entries = []
        for j, seg in enumerate(segments):
            pos = pelvis[k] if seg == "Pelvis" else (motion.positions[k, idx[j]] if np.all(np.isfinite(
                motion.positions[k, idx[j]])) else np.zeros(3))
            data = " ".join(f"{v:.9f}" for v in np.concatenate([quats[k, j], pos]))
            entries.append(f'("{LINK_TAG}{seg}" ("{LINK_TAG}{seg}" 1 {data} {zeros}))')
        joints = " ".join(f'("{JOINT_TAG}{j}" ("{JOINT_TAG}{j}" 1 0.0 0.0 0.0 {" ".join(["0.0"] * 6)}))'
                          for j in ("jL5S1", "jRightHip"))
        lines.append(f"{k + 1} {t0 + motion.t[k]:.6f} (({' '.join(entries)}) ({joints}))")
    path = Path(path)
    path.write_text("\n".join(lines) + "\n")
    return path


def adherent_dataset_files(root: str | os.PathLike) -> list[Path]:
    """The mocap logs inside an unzipped ADHERENT dataset folder (files whose first line holds
    ``XsensSuit::vLink::`` entries), sorted by name. Raises FileNotFoundError for a missing folder."""
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"{root} is not a folder; unzip the Zenodo record 6201915 there first")
    out = []
    for p in sorted(root.rglob("*")):
        if p.is_file() and p.suffix in (".txt", ".log"):
            with open(p, errors="replace") as fh:
                if LINK_TAG in fh.readline():
                    out.append(p)
    return out
