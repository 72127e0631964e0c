"""Atomic file writes shared by every long job (PPO runs, MANN training and fine-tuning, model files).

A file is written to a temporary name beside its destination, flushed to disk, then moved over it
with ``os.replace``: a reader, or a run resumed after a kill, sees the previous file or the new one,
never half of one. torch is imported only by :func:`atomic_torch_save`.

>>> import tempfile, pathlib
>>> p = pathlib.Path(tempfile.mkdtemp()) / "sub" / "a.bin"
>>> atomic_write_bytes(p, b"abc"); p.read_bytes()
b'abc'
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` (creating its folder) through a temporary file and ``os.replace``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def atomic_torch_save(obj, path: str | os.PathLike) -> Path:
    """``torch.save`` of ``obj`` to ``path`` through :func:`atomic_write_bytes`; returns the path."""
    import torch

    data = io.BytesIO()
    torch.save(obj, data)
    path = Path(path)
    atomic_write_bytes(path, data.getvalue())
    return path


def atomic_write_csv(path: str | os.PathLike, fields, rows) -> None:
    """Write ``rows`` (dicts with the keys ``fields``) as a CSV with that header, atomically."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, list(fields), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_bytes(path, buf.getvalue().encode())


def read_csv_rows(path: str | os.PathLike, fields, what: str) -> list[dict]:
    """The rows of a CSV written by :func:`atomic_write_csv` with exactly the header ``fields``; [] if absent.

    ``what`` names the file's kind in the error raised for another header.
    """
    path = Path(path)
    if not path.exists():
        return []
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        if tuple(reader.fieldnames or ()) != tuple(fields):
            raise ValueError(f"{path} is not a {what} CSV: columns {reader.fieldnames}, expected {list(fields)}")
        return list(reader)
