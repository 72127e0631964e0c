"""The human motion container shared by the BVH reader, the ADHERENT-log reader and the generator.

Taught in ``book/07_mocap_and_retargeting.ipynb``.

A :class:`HumanMotion` holds, for every frame, the world pose of each segment of a human skeleton:
positions (N, J, 3) in metres and orientations ᴵR_H (N, J, 3, 3), in a Z-up world frame with x
forward (the world of the robot chapters). BVH files are usually Y-up; :func:`read_bvh` converts.

Segment names are those of the source skeleton (``Hips``, ``LeftHip``... for CMU, the Xsens names
``Pelvis``, ``T8``... for our synthetic skeleton and the ADHERENT logs); ``segment_map`` says which
of them play the 13 WBGR segments of thesis Fig. 5.1 (see :mod:`adherent_lite.mocap.segments`).

>>> import numpy as np
>>> m = HumanMotion(t=np.arange(3) / 60, names=("Pelvis",), parents=np.array([-1]),
...                 positions=np.zeros((3, 1, 3)), orientations=np.tile(np.eye(3), (3, 1, 1, 1)))
>>> m.n_frames, round(m.frame_rate)
(3, 60)
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from adherent_lite.mocap.segments import detect_segment_map

ROTATION_TOL = 1e-5  # mocap files store rotations with a few decimals: looser than rigid.ROTATION_TOL


@dataclass(frozen=True)
class HumanMotion:
    """World poses of the segments of a human skeleton over time (Z-up world, metres).

    Attributes
    ----------
    t : (N,) timestamps in seconds, strictly increasing.
    names : the J segment names (joints of the skeleton, then end sites named ``<parent>_End``).
    parents : (J,) index of each segment's parent, -1 for the root.
    positions : (N, J, 3) segment origins in the world (NaN where the source has none).
    orientations : (N, J, 3, 3) ᴵR_H of each segment frame (NaN where the source has none).
    offsets : (J, 3) rest-pose offset of each segment in its parent's frame (world axes in the rest
        pose), metres; NaN when the source has no skeleton (ADHERENT logs).
    is_end_site : (J,) True for BVH ``End Site`` entries (no orientation of their own).
    segment_map : WBGR segment name -> name in ``names`` (see ``segments.detect_segment_map``).
    source : where the motion came from (a path or a description).
    """

    t: np.ndarray
    names: tuple[str, ...]
    parents: np.ndarray
    positions: np.ndarray
    orientations: np.ndarray
    offsets: np.ndarray | None = None
    is_end_site: np.ndarray | None = None
    segment_map: dict[str, str] | None = None
    source: str = ""
    metadata: dict = field(default_factory=dict)

    def __post_init__(self):
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1 or t.size < 1:
            raise ValueError(f"t must be a 1-D array of timestamps; got shape {t.shape}")
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise ValueError("t must be finite and strictly increasing")
        names = tuple(self.names)
        if not all(isinstance(n, str) for n in names) or len(set(names)) != len(names):
            raise ValueError("names must be unique strings")
        J, N = len(names), t.size
        parents = np.asarray(self.parents, dtype=int)
        if parents.shape != (J,) or np.any(parents >= np.arange(J)) or np.any(parents < -1):
            raise ValueError(f"parents must have shape ({J},) with parents[j] < j (-1 for a root); got {parents}")
        positions = np.asarray(self.positions, dtype=float)
        orientations = np.asarray(self.orientations, dtype=float)
        if positions.shape != (N, J, 3):
            raise ValueError(f"positions must have shape ({N}, {J}, 3); got {positions.shape}")
        if orientations.shape != (N, J, 3, 3):
            raise ValueError(f"orientations must have shape ({N}, {J}, 3, 3); got {orientations.shape}")
        known = np.all(np.isfinite(orientations), axis=(0, 2, 3))
        if np.any(np.isinf(orientations)) or np.any(np.isinf(positions)):
            raise ValueError("positions and orientations must not contain inf (use NaN for unknown)")
        R = orientations[:, known]
        if R.size:
            err = np.max(np.abs(np.einsum("njik,njil->njkl", R, R) - np.eye(3)))
            det = np.linalg.det(R)
            if err > ROTATION_TOL or np.any(det <= 0):
                raise ValueError(f"orientations must be rotation matrices (R^T R = I within {ROTATION_TOL:g}, "
                                 f"det = +1); got max |R^T R - I| = {err:.3g}, min det = {det.min():.3g}")
        offsets = np.full((J, 3), np.nan) if self.offsets is None else np.asarray(self.offsets, dtype=float)
        if offsets.shape != (J, 3):
            raise ValueError(f"offsets must have shape ({J}, 3); got {offsets.shape}")
        end = np.zeros(J, bool) if self.is_end_site is None else np.asarray(self.is_end_site, dtype=bool)
        if end.shape != (J,):
            raise ValueError(f"is_end_site must have shape ({J},); got {end.shape}")
        segment_map = self.segment_map
        if segment_map is None:
            segment_map = detect_segment_map(names)
        elif any(v not in names for v in segment_map.values()):
            missing = sorted(v for v in segment_map.values() if v not in names)
            raise ValueError(f"segment_map refers to segments not in names: {missing}")
        for key, value in (("t", t), ("parents", parents), ("positions", positions),
                           ("orientations", orientations), ("offsets", offsets), ("is_end_site", end)):
            value.setflags(write=False)
            object.__setattr__(self, key, value)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "segment_map", None if segment_map is None else dict(segment_map))

    # --- sizes and look-ups ----------------------------------------------------------------------
    @property
    def n_frames(self) -> int:
        return int(self.t.size)

    @property
    def n_segments(self) -> int:
        return len(self.names)

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def frame_rate(self) -> float:
        """Mean frames per second (1 / mean frame time); inf for a single frame."""
        return float(1.0 / np.mean(np.diff(self.t))) if self.t.size > 1 else float("inf")

    def index(self, name: str) -> int:
        """Index of segment ``name`` (a skeleton name or, through ``segment_map``, a WBGR name)."""
        if not isinstance(name, str):
            raise TypeError(f"segment name must be a string; got {type(name).__name__}")
        if name in self.names:
            return self.names.index(name)
        if self.segment_map and name in self.segment_map:
            return self.names.index(self.segment_map[name])
        import difflib

        close = difflib.get_close_matches(name, list(self.names) + list(self.segment_map or ()), n=4)
        hint = f"; did you mean {', '.join(map(repr, close))}?" if close else ""
        raise ValueError(f"unknown segment {name!r}{hint}")

    def position(self, name: str) -> np.ndarray:
        """(N, 3) world position of a segment."""
        return self.positions[:, self.index(name)]

    def orientation(self, name: str) -> np.ndarray:
        """(N, 3, 3) world orientation ᴵR_H of a segment."""
        return self.orientations[:, self.index(name)]

    # --- editing ---------------------------------------------------------------------------------
    def slice(self, start: int = 0, stop: int | None = None, step: int = 1) -> HumanMotion:
        """Frames ``start:stop:step`` (e.g. ``step=2`` turns a 120 Hz CMU clip into 60 Hz)."""
        for key, value in (("start", start), ("step", step)):
            if not isinstance(value, (int, np.integer)):
                raise TypeError(f"{key} must be an integer; got {type(value).__name__}")
        if step < 1:
            raise ValueError(f"step must be >= 1; got {step}")
        sel = np.arange(self.n_frames)[start:stop:step]
        if sel.size == 0:
            raise ValueError(f"slice {start}:{stop}:{step} selects no frame of {self.n_frames}")
        return replace(self, t=self.t[sel], positions=self.positions[sel], orientations=self.orientations[sel])

    def resample(self, frame_rate: float) -> HumanMotion:
        """Subsample to ``frame_rate`` Hz by keeping every k-th frame; the rate must divide the source's."""
        if not frame_rate > 0:
            raise ValueError(f"frame_rate must be positive; got {frame_rate}")
        k = self.frame_rate / frame_rate
        if abs(k - round(k)) > 1e-3 or round(k) < 1:
            raise ValueError(f"frame_rate {frame_rate} Hz does not divide the motion's {self.frame_rate:.3f} Hz")
        return self.slice(step=int(round(k)))


def chain_positions(parents: np.ndarray, offsets: np.ndarray, root_positions: np.ndarray,
                    orientations: np.ndarray) -> np.ndarray:
    """Segment origins (N, J, 3) from the root positions (N, 3), world orientations (N, J, 3, 3) and
    rest offsets (J, 3): p_j = p_parent + ᴵR_parent o_j (the position part of thesis Eq. 1.2.18)."""
    N, J = orientations.shape[:2]
    positions = np.empty((N, J, 3))
    for j, p in enumerate(parents):
        if p < 0:
            positions[:, j] = root_positions
        else:
            positions[:, j] = positions[:, p] + orientations[:, p] @ offsets[j]
    return positions
