"""Triangle meshes for the pictures: a binary/ASCII STL reader and vertex-clustering decimation.

Taught in ``book/00_preface.ipynb`` (and used by 02, 06 and 07).

The iCub v2.7 visual meshes weigh 13.7 MB as STL; embedding them verbatim in every static HTML
scene would make notebooks heavy, so :func:`decimate` snaps vertices to a grid (vertex clustering,
Rossignac & Borrel 1993) and drops the triangles that collapse.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from adherent_lite.checks import as_array


def read_stl(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read an STL file into (vertices (V, 3), faces (F, 3)) with shared vertices merged.

    Raises ValueError for a file that is neither a valid binary nor an ASCII STL.
    """
    raw = Path(path).read_bytes()
    triangles = _binary_triangles(raw)
    if triangles is None:
        triangles = _ascii_triangles(raw, path)
    vertices, inverse = np.unique(triangles.reshape(-1, 3), axis=0, return_inverse=True)
    return vertices, inverse.reshape(-1, 3)


def _binary_triangles(raw: bytes) -> np.ndarray | None:
    if len(raw) < 84:
        return None
    count = int(np.frombuffer(raw, dtype="<u4", count=1, offset=80)[0])
    if len(raw) != 84 + 50 * count:
        return None
    record = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    return np.frombuffer(raw, dtype=record, count=count, offset=84)["v"].astype(float)


def _ascii_triangles(raw: bytes, path) -> np.ndarray:
    text = raw.decode("ascii", errors="replace")
    if not text.lstrip().startswith("solid"):
        raise ValueError(f"{path}: not an STL file (neither binary size nor 'solid' header match)")
    coords = [line.split()[1:4] for line in text.splitlines() if line.strip().startswith("vertex")]
    if not coords or len(coords) % 3:
        raise ValueError(f"{path}: malformed ASCII STL ({len(coords)} vertices)")
    return np.array(coords, dtype=float).reshape(-1, 3, 3)


def decimate(vertices: np.ndarray, faces: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertex clustering: merge the vertices falling in the same cube of side ``cell``.

    Each cluster is replaced by the mean of its vertices; faces that lose a corner are dropped, as
    are duplicates. ``cell`` is in the units of ``vertices``.

    >>> v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.01, 0, 0]], float)
    >>> f = np.array([[0, 1, 2], [0, 3, 2]])
    >>> decimate(v, f, cell=0.1)[1].shape
    (1, 3)
    """
    vertices = as_array(vertices, ("V", 3), "vertices")
    faces = as_array(faces, ("F", 3), "faces").astype(np.int64)
    if not cell > 0:
        raise ValueError(f"cell must be positive; got {cell}")
    keys = np.floor(vertices / cell).astype(np.int64)
    _, cluster, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    cluster = cluster.ravel()
    centres = np.zeros((counts.size, 3))
    np.add.at(centres, cluster, vertices)
    centres /= counts[:, None]
    new_faces = cluster[faces]
    keep = (new_faces[:, 0] != new_faces[:, 1]) & (new_faces[:, 1] != new_faces[:, 2]) & (new_faces[:, 0] != new_faces[:, 2])
    new_faces = new_faces[keep]
    if new_faces.size:
        new_faces = np.unique(new_faces, axis=0)
    used, remap = np.unique(new_faces, return_inverse=True)
    return centres[used], remap.reshape(-1, 3)


@functools.lru_cache(maxsize=256)
def load_mesh(path: str, scale: tuple[float, float, float], cell: float) -> tuple[np.ndarray, np.ndarray]:
    """Read, scale and decimate a mesh file (cached per process)."""
    vertices, faces = read_stl(path)
    vertices = vertices * np.asarray(scale)
    return decimate(vertices, faces, cell) if cell > 0 else (vertices, faces)
