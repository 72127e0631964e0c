"""Files of a PPO run: atomic writes, the per-iteration CSV log, checkpoints (thesis §4.2.2 runs).

Taught in ``book/05_policy_gradients_ppo.ipynb`` (the shipped Pendulum logs) and
``book/06_push_recovery.ipynb`` (resuming the push-recovery run). A checkpoint is one
``torch.save`` file of plain tensors, numbers, strings, lists and dicts (loadable with
``weights_only=True``) tagged with :data:`FORMAT`; :meth:`adherent_lite.rl.ppo.PPO.state_dict` says what
it holds. Every file is written atomically (temporary file, then ``os.replace``), so a run killed
mid-write leaves the previous file intact.
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

import torch

from adherent_lite.atomic_files import atomic_torch_save, atomic_write_bytes

FORMAT = "adherent_lite.rl.PPO/1"
"""The ``"format"`` entry of every PPO checkpoint (checked by :func:`read_state`)."""


def write_history_csv(history: list[dict], path: str | os.PathLike) -> None:
    """Write one row per dict of ``history`` to ``path`` as CSV (all columns ever logged), atomically."""
    columns: list[str] = []
    for row in history:
        columns += [k for k in row if k not in columns]
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=columns, restval="")
    writer.writeheader()
    writer.writerows(history)
    atomic_write_bytes(Path(path), text.getvalue().encode())


def save_state(state: dict, path: str | os.PathLike) -> Path:
    """Write a checkpoint dict to ``path`` atomically with ``torch.save``; returns the path."""
    return atomic_torch_save(state, path)


def read_state(path: str | os.PathLike) -> dict:
    """The checkpoint dict at ``path``; FileNotFoundError if absent, ValueError if it is not a PPO checkpoint."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"checkpoint {path} does not exist")
    state = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise ValueError(f"{path} is not a PPO checkpoint written by adherent_lite.rl.PPO.save")
    return state
