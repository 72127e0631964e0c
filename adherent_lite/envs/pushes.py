"""Pushes of the push-recovery environment (thesis §4.1.3): random schedules of external forces on the base.

Taught in book/06_push_recovery.ipynb.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from adherent_lite.checks import as_rng

PUSH_MAGNITUDE = 200.0
"""Magnitude (N) of the training pushes (§4.1.3: 200 N for 0.2 s)."""

PUSH_LINKS = {"base": "root_link", "chest": "chest", "elbow": "l_elbow_1"}
"""Aliases for the links pushed in §4.3.3: base, chest and (left) elbow. Any PyBullet link name works."""


def uniform_sphere(rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    """Unit vectors uniformly distributed on the sphere (normalized Gaussian samples).

    >>> v = uniform_sphere(np.random.default_rng(0), 4)
    >>> v.shape, bool(np.allclose(np.linalg.norm(v, axis=1), 1.0))
    ((4, 3), True)
    """
    rng = as_rng(rng, "rng")
    shape = (3,) if n is None else (int(n), 3)
    while True:
        v = rng.standard_normal(shape)
        norm = np.linalg.norm(v, axis=-1, keepdims=True)
        if np.all(norm > 1e-12):
            return v / norm


@dataclass(frozen=True)
class Push:
    """An external force ``force`` (N, inertial frame) on link ``link`` from ``start`` for ``duration`` s."""

    start: float
    duration: float
    force: tuple[float, float, float]
    link: str = "root_link"

    def __post_init__(self):
        if not (np.isfinite(self.start) and self.start >= 0):
            raise ValueError(f"push start must be a finite time >= 0; got {self.start}")
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"push duration must be > 0; got {self.duration}")
        force = np.asarray(self.force, dtype=float)
        if force.shape != (3,) or not np.all(np.isfinite(force)):
            raise ValueError(f"push force must be a finite 3-vector; got {self.force!r}")
        object.__setattr__(self, "force", tuple(float(f) for f in force))
        object.__setattr__(self, "link", PUSH_LINKS.get(self.link, self.link))

    @property
    def end(self) -> float:
        return self.start + self.duration

    @property
    def magnitude(self) -> float:
        return float(np.linalg.norm(self.force))


def sample_push_schedule(rng: np.random.Generator, horizon: float, magnitude: float = PUSH_MAGNITUDE,
                         duration: float = 0.2, mean_interval: float = 5.0, link: str = "root_link",
                         first_start: float = 0.0) -> list[Push]:
    """Random pushes over ``[first_start, horizon)`` (§4.1.3): spherical directions, uniform intervals.

    Onset-to-onset intervals are U(duration, 2 mean_interval - duration) (mean ``mean_interval``, no
    overlap); the first onset is ``first_start`` plus one such interval.

    >>> pushes = sample_push_schedule(np.random.default_rng(0), horizon=60.0)
    >>> 6 <= len(pushes) <= 18, pushes[0].magnitude
    (True, 200.0)
    """
    for name, value in (("horizon", horizon), ("magnitude", magnitude), ("duration", duration),
                        ("mean_interval", mean_interval), ("first_start", first_start)):
        if not np.isfinite(value) or value < 0:
            raise ValueError(f"{name} must be a finite number >= 0; got {value}")
    if duration <= 0:
        raise ValueError(f"duration must be > 0; got {duration}")
    if mean_interval < duration:
        raise ValueError(f"mean_interval ({mean_interval}) must be >= duration ({duration})")
    pushes, t = [], float(first_start)
    while True:
        t += rng.uniform(duration, 2.0 * mean_interval - duration)
        if t >= horizon:
            return pushes
        pushes.append(Push(t, duration, tuple(magnitude * uniform_sphere(rng)), link))


