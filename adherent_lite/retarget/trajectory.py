"""The retargeted robot trajectory: what :func:`adherent_lite.retarget.retarget` returns and the MANN
chapter trains on. Saved to and loaded from ``.npz``.

Taught in ``book/07_mocap_and_retargeting.ipynb``.

>>> import numpy as np
>>> N = 3
>>> H = np.tile(np.eye(4), (N, 1, 1))
>>> traj = RetargetedTrajectory(t=np.arange(N) / 60, base_poses=H, joint_positions=np.zeros((N, 32)),
...     joint_velocities=np.zeros((N, 32)), support_foot=np.array(["left"] * N), support_vertex=np.zeros(N, int),
...     contact_points=np.zeros((N, 3)), orientation_errors=np.zeros((N, 12)))
>>> traj.n_frames, traj.base_positions.shape
(3, (3, 3))
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from adherent_lite.checks import as_times
from adherent_lite.retarget.wbgr import TARGET_LINKS

FORMAT_VERSION = 1


@dataclass(frozen=True)
class RetargetedTrajectory:
    """A retargeted motion of the robot.

    Attributes
    ----------
    t : (N,) timestamps [s].
    base_poses : (N, 4, 4) ᴵH_B of the base (``root_link``).
    joint_positions : (N, 32) s, in ``robot.joint_names`` order [rad].
    joint_velocities : (N, 32) ṡ by central differences (``np.gradient``) [rad/s].
    support_foot : (N,) "left" or "right", the foot owning the contact vertex (thesis §5.3.1).
    support_vertex : (N,) 0..7, index of the contact vertex (0–3 left sole, 4–7 right sole).
    contact_points : (N, 3) world position of the contact vertex.
    orientation_errors : (N, 12) angle [rad] between each target link and its target (Eq. 5.1.1).
    link_names : the 12 target links, in the column order of ``orientation_errors``.
    joint_names : the 32 joints, in the column order of the joint arrays.
    base_method : "feasible" (Eq. 5.3.1) or "wbgr" (human pelvis).
    source : the human motion it came from.
    """

    t: np.ndarray
    base_poses: np.ndarray
    joint_positions: np.ndarray
    joint_velocities: np.ndarray
    support_foot: np.ndarray
    support_vertex: np.ndarray
    contact_points: np.ndarray
    orientation_errors: np.ndarray
    link_names: tuple[str, ...] = TARGET_LINKS
    joint_names: tuple[str, ...] = ()
    base_method: str = "feasible"
    source: str = ""
    metadata: dict = field(default_factory=dict)

    def __post_init__(self):
        t = as_times(self.t, increasing=True)
        N = t.size
        s = np.asarray(self.joint_positions, dtype=float)
        n = s.shape[1] if s.ndim == 2 else -1
        expect = {"base_poses": (N, 4, 4), "joint_positions": (N, n), "joint_velocities": (N, n),
                  "support_foot": (N,), "support_vertex": (N,), "contact_points": (N, 3),
                  "orientation_errors": (N, len(self.link_names))}
        arrays = {}
        for name, shape in expect.items():
            value = np.asarray(getattr(self, name))
            if value.shape != shape or n < 1:
                raise ValueError(f"{name} must have shape {shape}; got {value.shape}")
            if value.dtype.kind == "f" and not np.all(np.isfinite(value)):
                raise ValueError(f"{name} must be finite")
            arrays[name] = value
        if not set(np.unique(arrays["support_foot"])) <= {"left", "right"}:
            raise ValueError("support_foot entries must be 'left' or 'right'")
        if np.any((arrays["support_vertex"] < 0) | (arrays["support_vertex"] > 7)):
            raise ValueError("support_vertex entries must be in 0..7")
        H = arrays["base_poses"].astype(float)
        R = H[:, :3, :3]
        if np.max(np.abs(R.transpose(0, 2, 1) @ R - np.eye(3))) > 1e-6 or np.any(np.abs(H[:, 3] - [0, 0, 0, 1]) > 1e-9):
            raise ValueError("base_poses must be homogeneous transforms (rotation block, last row 0 0 0 1)")
        joint_names = tuple(self.joint_names)
        if joint_names and len(joint_names) != n:
            raise ValueError(f"joint_names must have {n} names; got {len(joint_names)}")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "joint_names", joint_names)
        object.__setattr__(self, "link_names", tuple(self.link_names))
        for name, value in arrays.items():
            object.__setattr__(self, name, value.astype(str) if name == "support_foot" else
                               value.astype(int) if name == "support_vertex" else value.astype(float))

    @property
    def n_frames(self) -> int:
        return int(self.t.size)

    @property
    def base_positions(self) -> np.ndarray:
        return self.base_poses[:, :3, 3]

    @property
    def base_rotations(self) -> np.ndarray:
        return self.base_poses[:, :3, :3]

    def save(self, path: str | os.PathLike) -> Path:
        """Write a compressed ``.npz`` (arrays plus names and method) and return its path."""
        path = Path(path)
        data = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "metadata"}
        data["link_names"] = np.array(self.link_names)
        data["joint_names"] = np.array(self.joint_names)
        data["format_version"] = np.array(FORMAT_VERSION)
        np.savez_compressed(path, **data)
        return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")

    @classmethod
    def load(cls, path: str | os.PathLike) -> RetargetedTrajectory:
        """Read a file written by :meth:`save` (ValueError for a file of another kind)."""
        with np.load(Path(path), allow_pickle=False) as data:
            if "format_version" not in data or int(data["format_version"]) != FORMAT_VERSION:
                raise ValueError(f"{path} is not a RetargetedTrajectory file (format {FORMAT_VERSION})")
            kwargs = {f.name: data[f.name] for f in fields(cls) if f.name in data and f.name != "metadata"}
        for key in ("link_names", "joint_names"):
            kwargs[key] = tuple(str(x) for x in kwargs[key])
        for key in ("base_method", "source"):
            kwargs[key] = str(kwargs[key])
        return cls(**kwargs)
