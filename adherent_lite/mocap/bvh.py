"""BVH (Biovision Hierarchy) motion files: reader with forward kinematics (the writer is
:mod:`adherent_lite.mocap.bvh_writer`).

Taught in ``book/07_mocap_and_retargeting.ipynb``.

A BVH file has a ``HIERARCHY`` block (a tree of joints, each with an ``OFFSET`` from its parent and
a list of ``CHANNELS``, plus ``End Site`` leaves) and a ``MOTION`` block (``Frames:``, ``Frame
Time:``, then one line of channel values per frame). A joint's pose in its parent is

    ᵖH_j = [ R_c1(a1) R_c2(a2) R_c3(a3) ,  t_j ]

with the rotation channels composed left to right in the order the file lists them (intrinsic
rotations, angles in degrees), and t_j the position channels when the joint has them, else its
OFFSET (position channels *replace* the offset, the convention of MotionBuilder/CMU exports).
World poses follow by chaining ᴵH_j = ᴵH_p ᵖH_j down the tree (thesis Eq. 1.2.18 for a tree of
spherical joints).

:func:`read_bvh` returns a :class:`~adherent_lite.mocap.motion.HumanMotion` in the book's world:
Z up, x forward, metres. A Y-up file (the usual case, subject facing +Z) is mapped by the proper
rotation P (x_w = z_b, y_w = x_b, z_w = y_b): positions p_w = s P p_b, orientations R_w = P R_b Pᵀ,
so a segment frame aligned with the file's axes in the rest pose stays aligned with the world's.

Why not a PyPI reader: ``bvh`` (2017) does no kinematics, and ``bvhio`` pins exact versions of two
extra packages and builds one Python object per joint and frame (slow for the hour-long dataset);
neither reports the line of a malformed entry. The reader here is cross-checked against pinocchio
forward kinematics of the same skeleton in tests/test_mocap_bvh.py.

>>> import tempfile, os
>>> text = '''HIERARCHY
... ROOT Hips
... {
...   OFFSET 0 0 0
...   CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
...   JOINT Chest
...   {
...     OFFSET 0 10 0
...     CHANNELS 3 Zrotation Xrotation Yrotation
...     End Site
...     {
...       OFFSET 0 20 0
...     }
...   }
... }
... MOTION
... Frames: 1
... Frame Time: 0.0166667
... 0 100 0 0 0 0 0 0 0
... '''
>>> path = os.path.join(tempfile.mkdtemp(), "tiny.bvh")
>>> _ = open(path, "w").write(text)
>>> m = read_bvh(path, scale=0.01)
>>> m.names, m.position("Chest_End")[0].round(3).tolist()
(('Hips', 'Chest', 'Chest_End'), [0.0, 0.0, 1.3])
"""

from __future__ import annotations

import gzip
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from adherent_lite.checks import as_choice
from adherent_lite.mocap.motion import HumanMotion

_AXES = {"X": 0, "Y": 1, "Z": 2}
_ROTATIONS = {"Xrotation": "X", "Yrotation": "Y", "Zrotation": "Z"}
_POSITIONS = {"Xposition": 0, "Yposition": 1, "Zposition": 2}
# world <- file axes for a Y-up file (x_w = z_b, y_w = x_b, z_w = y_b); identity for Z-up files
AXIS_MAPS = {"y": np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]), "z": np.eye(3)}
_UNIT_GUESSES = ((0.8, 2.5, 1.0, "m"), (80.0, 250.0, 0.01, "cm"), (800.0, 2500.0, 0.001, "mm"),
                 (31.0, 99.0, 0.0254, "inch"))


class BVHError(ValueError):
    """A malformed BVH file; the message starts with ``path:line:``."""

    def __init__(self, path, line: int, message: str):
        super().__init__(f"{path}:{line}: {message}")
        self.path, self.line = str(path), line


@dataclass
class BVHSkeleton:
    """The HIERARCHY block: joints (and end sites) in file order.

    ``offsets`` are in file units and axes; ``channels[j]`` lists the channel names of joint j
    (empty for end sites); ``columns[j]`` the first column of joint j in a motion line.
    """

    names: list[str]
    parents: list[int]
    offsets: np.ndarray
    channels: list[tuple[str, ...]]
    columns: list[int]
    is_end_site: list[bool]

    @property
    def n_channels(self) -> int:
        return sum(len(c) for c in self.channels)


# -------------------------------------------------------------------------------------------------
# reading
# -------------------------------------------------------------------------------------------------


def read_bvh(path: str | os.PathLike, scale: float | str = "auto", up: str = "y",
             segment_map: dict[str, str] | None = None) -> HumanMotion:
    """Read a BVH file (or a gzipped one, ``.bvh.gz``) into a :class:`HumanMotion` (Z-up world, metres).

    ``scale`` multiplies file units into metres; ``"auto"`` picks m, cm, mm or inches from the
    height of the rest pose (a 0.8–2.5 m figure) and raises ValueError when none fits. ``up`` is the
    file's vertical axis (``"y"``, the BVH custom, or ``"z"``). ``segment_map`` overrides the
    detected WBGR segment map (see :func:`adherent_lite.mocap.segments.detect_segment_map`).
    Malformed files raise :class:`BVHError` (a ValueError) naming the line.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"BVH file {path} not found")
    as_choice(up, "up", tuple(AXIS_MAPS))
    raw = path.read_bytes()
    text = (gzip.decompress(raw) if path.suffix.lower() == ".gz" else raw).decode(errors="replace")
    skeleton, frame_time, values = parse_bvh(text, path)
    scale = _resolve_scale(skeleton, scale, up, path)
    positions, orientations = forward_kinematics(skeleton, values)
    P = AXIS_MAPS[up]
    positions = scale * positions @ P.T
    orientations = P @ orientations @ P.T
    offsets = scale * skeleton.offsets @ P.T
    t = np.arange(values.shape[0]) * frame_time
    return HumanMotion(t=t, names=tuple(skeleton.names), parents=np.array(skeleton.parents),
                       positions=positions, orientations=orientations, offsets=offsets,
                       is_end_site=np.array(skeleton.is_end_site), segment_map=segment_map,
                       source=str(path), metadata={"format": "bvh", "scale": scale, "up": up})


def _resolve_scale(skeleton: BVHSkeleton, scale, up: str, path) -> float:
    if isinstance(scale, str):
        if scale != "auto":
            raise ValueError(f"scale must be a positive number or 'auto'; got {scale!r}")
        rest = rest_positions(skeleton)[:, _AXES[up.upper()]]
        height = float(rest.max() - rest.min())
        for lo, hi, factor, _ in _UNIT_GUESSES:
            if lo <= height <= hi:
                return factor
        raise ValueError(f"{path}: cannot guess the length unit from a rest-pose height of {height:g} "
                         "file units; pass scale= (metres per file unit)")
    try:
        value = float(scale)
    except (TypeError, ValueError) as err:
        raise TypeError(f"scale must be a number or 'auto'; got {type(scale).__name__}") from err
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"scale must be positive and finite; got {scale}")
    return value


def parse_bvh(text: str, path="<string>") -> tuple[BVHSkeleton, float, np.ndarray]:
    """Parse BVH text into (skeleton, frame time [s], channel values (N, C) in file units/degrees)."""
    lines = text.splitlines()
    header_end = next((i + 1 for i, line in enumerate(lines) if line.lstrip().startswith("Frame Time")), len(lines))
    tokens = [(tok, i + 1) for i, line in enumerate(lines[:header_end]) for tok in line.split()]
    pos = 0

    def take(expected: str | None = None) -> tuple[str, int]:
        nonlocal pos
        if pos >= len(tokens):
            last = tokens[-1][1] if tokens else 1
            raise BVHError(path, last, f"unexpected end of file{f', expected {expected!r}' if expected else ''}")
        tok, line = tokens[pos]
        if expected is not None and tok != expected:
            raise BVHError(path, line, f"expected {expected!r}, got {tok!r}")
        pos += 1
        return tok, line

    def number(what: str) -> float:
        tok, line = take()
        try:
            return float(tok)
        except ValueError:
            raise BVHError(path, line, f"{what} must be a number; got {tok!r}") from None

    names, parents, offsets, channels, columns, is_end = [], [], [], [], [], []
    column = 0

    def joint(name: str, parent: int, end_site: bool) -> None:
        nonlocal column
        index = len(names)
        names.append(name)
        parents.append(parent)
        is_end.append(end_site)
        take("{")
        take("OFFSET")
        offsets.append([number("OFFSET x"), number("OFFSET y"), number("OFFSET z")])
        chans: tuple[str, ...] = ()
        columns.append(column)
        if not end_site:
            _, line = take("CHANNELS")
            count_tok, count_line = take()
            if not count_tok.isdigit():
                raise BVHError(path, count_line, f"CHANNELS count must be an integer; got {count_tok!r}")
            chans = tuple(take()[0] for _ in range(int(count_tok)))
            bad = [c for c in chans if c not in _ROTATIONS and c not in _POSITIONS]
            if bad:
                raise BVHError(path, line, f"unknown channel {bad[0]!r} for joint {name!r} (expected "
                                           "Xposition/Yposition/Zposition/Xrotation/Yrotation/Zrotation)")
            if len(set(chans)) != len(chans):
                raise BVHError(path, line, f"repeated channel in joint {name!r}: {chans}")
            column += len(chans)
        channels.append(chans)
        while True:
            tok, line = take()
            if tok == "}":
                return
            if end_site:
                raise BVHError(path, line, f"End Site of {names[parent]!r} cannot have children; got {tok!r}")
            if tok == "JOINT":
                child, child_line = take()
                if child in names or child == "{":
                    raise BVHError(path, child_line, f"bad or duplicate joint name {child!r}")
                joint(child, index, False)
            elif tok == "End":
                take("Site")
                joint(f"{name}_End", index, True)
            else:
                raise BVHError(path, line, f"expected JOINT, End Site or '}}' in joint {name!r}; got {tok!r}")

    take("HIERARCHY")
    take("ROOT")
    root, _ = take()
    joint(root, -1, False)
    tok, line = take("MOTION")
    take("Frames:")
    count_tok, count_line = take()
    if not count_tok.isdigit():
        raise BVHError(path, count_line, f"Frames must be a non-negative integer; got {count_tok!r}")
    n_frames = int(count_tok)
    take("Frame")
    take("Time:")
    frame_time = number("Frame Time")
    if not frame_time > 0:
        raise BVHError(path, tokens[pos - 1][1], f"Frame Time must be positive; got {frame_time}")
    skeleton = BVHSkeleton(names, parents, np.array(offsets, dtype=float), channels, columns, is_end)
    if n_frames < 1:
        raise BVHError(path, count_line, "the MOTION block has no frame (Frames: 0)")
    first_line = tokens[pos - 1][1]  # line index (0-based) of the first motion line == this 1-based number
    values = _parse_motion(lines, first_line, n_frames, skeleton.n_channels, path)
    return skeleton, frame_time, values


def _parse_motion(lines: list[str], start: int, n_frames: int, n_channels: int, path) -> np.ndarray:
    rows, numbers = [], []
    i = start
    while len(rows) < n_frames:
        if i >= len(lines):
            raise BVHError(path, len(lines), f"truncated MOTION block: Frames: {n_frames} but only "
                                             f"{len(rows)} frame lines")
        fields = lines[i].split()
        i += 1
        if not fields:
            continue
        if len(fields) != n_channels:
            raise BVHError(path, i, f"frame {len(rows)} has {len(fields)} values; the hierarchy declares "
                                    f"{n_channels} channels")
        rows.append(i)
        numbers.extend(fields)
    extra = next((k + 1 for k in range(i, len(lines)) if lines[k].strip()), None)
    if extra is not None:
        raise BVHError(path, extra, f"more frame lines than Frames: {n_frames}")
    try:
        values = np.array(numbers, dtype=float).reshape(n_frames, n_channels)
    except ValueError:
        for f, line in enumerate(rows):
            for tok in numbers[f * n_channels:(f + 1) * n_channels]:
                try:
                    float(tok)
                except ValueError:
                    raise BVHError(path, line, f"non-numeric value {tok!r} in frame {f}") from None
        raise
    if not np.all(np.isfinite(values)):
        f = int(np.argwhere(~np.isfinite(values))[0, 0])
        raise BVHError(path, rows[f], f"non-finite value (nan/inf) in frame {f}")
    return values


def _elemental(axis: str, angle: np.ndarray) -> np.ndarray:
    """Batched rotation about a coordinate axis, (N,) radians -> (N, 3, 3)."""
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros(angle.shape + (3, 3))
    i = _AXES[axis]
    j, k = (i + 1) % 3, (i + 2) % 3
    R[..., i, i] = 1.0
    R[..., j, j] = c
    R[..., k, k] = c
    R[..., k, j] = s
    R[..., j, k] = -s
    return R


def local_transforms(skeleton: BVHSkeleton, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint local translation (N, J, 3) and rotation (N, J, 3, 3) in file units and axes."""
    N, J = values.shape[0], len(skeleton.names)
    translation = np.broadcast_to(skeleton.offsets, (N, J, 3)).copy()
    rotation = np.broadcast_to(np.eye(3), (N, J, 3, 3)).copy()
    for j, chans in enumerate(skeleton.channels):
        R = None
        for k, name in enumerate(chans):
            col = values[:, skeleton.columns[j] + k]
            if name in _POSITIONS:
                translation[:, j, _POSITIONS[name]] = col
            else:
                E = _elemental(_ROTATIONS[name], np.radians(col))
                R = E if R is None else R @ E
        if any(c in _POSITIONS for c in chans):
            missing = [a for a, c in zip("XYZ", ("Xposition", "Yposition", "Zposition")) if c not in chans]
            for axis in missing:  # a partial set of position channels keeps the offset on the others
                translation[:, j, _AXES[axis]] = skeleton.offsets[j, _AXES[axis]]
        if R is not None:
            rotation[:, j] = R
    return translation, rotation


def forward_kinematics(skeleton: BVHSkeleton, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World positions (N, J, 3) and orientations (N, J, 3, 3) of every joint/end site (file axes)."""
    translation, rotation = local_transforms(skeleton, values)
    positions = np.empty_like(translation)
    orientations = np.empty_like(rotation)
    for j, p in enumerate(skeleton.parents):
        if p < 0:
            positions[:, j] = translation[:, j]
            orientations[:, j] = rotation[:, j]
        else:
            positions[:, j] = positions[:, p] + np.einsum("nab,nb->na", orientations[:, p], translation[:, j])
            orientations[:, j] = orientations[:, p] @ rotation[:, j]
    return positions, orientations


def rest_positions(skeleton: BVHSkeleton) -> np.ndarray:
    """(J, 3) joint positions in the rest pose (all channels zero, offsets chained), file units."""
    out = np.zeros((len(skeleton.names), 3))
    for j, p in enumerate(skeleton.parents):
        out[j] = skeleton.offsets[j] + (out[p] if p >= 0 else 0.0)
    return out
