"""Palm-contact datasets: frames grouped by contact, the contact-level split, and skin-log files.

Taught in ``book/A1_texture_classification.ipynb``.

A dataset of thesis Appendix A is a set of *contacts* (the palm pressed on a plain or a rough
rock), each a sequence of palm images recorded for its whole duration. The classifier sees single
frames, but frames of one contact are strongly correlated, so train and test sets must be split by
contact — no frame of a test contact may be seen in training — otherwise the test accuracy
measures memory, not generalization (:func:`split_by_contact`).

Real skin logs plug in through two small file layouts read by :func:`read_skin_log` and written
by :func:`write_skin_log` (taxel k is skin channel 96 + k of the hand, see
:mod:`adherent_lite.texture.layout`):

* **CSV**, one frame per line: ``contact_id,label,t0,...,t47`` — an integer contact id, the class
  (``0``/``plain`` or ``1``/``rough``) and the 48 readings in [0, 255]. Blank lines and lines
  starting with ``#`` are skipped; an optional header line starts with ``contact_id``.
* **NPZ** with arrays ``frames`` (N, 48), ``labels`` (N,), ``contact_ids`` (N,).

A raw stream without contact ids can be cut into contacts with :func:`segment_contacts`, the rule
the original implementation used to extract its ground truth (the norm of the 48 palm readings
above a threshold for long enough).

>>> import numpy as np
>>> frames = np.zeros((6, 48)); frames[:, 0] = 50
>>> d = ContactDataset.from_frames(frames, labels=[0, 0, 0, 1, 1, 1], contact_ids=[7, 7, 7, 9, 9, 9])
>>> len(d), d.contacts.tolist(), d.contact_labels.tolist()
(6, [7, 9], [0, 1])
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from adherent_lite.checks import as_array, as_count, as_real, as_rng
from adherent_lite.texture.layout import N_TAXELS, PalmLayout, check_images, frames_to_images, images_to_frames

CLASSES = ("plain", "rough")
"""Class names; label 0 is a plain rock, label 1 a rough rock (thesis §A)."""


def _check_labels(labels, n: int) -> np.ndarray:
    arr = np.asarray(labels)
    if arr.shape != (n,):
        raise ValueError(f"labels must have shape ({n},), one per frame; got {arr.shape}")
    if not (np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)) or arr.dtype == bool:
        raise TypeError(f"labels must be integers 0 (plain) or 1 (rough); got dtype {arr.dtype}")
    if not np.isin(arr, (0, 1)).all():
        bad = arr[~np.isin(arr, (0, 1))][:3]
        raise ValueError(f"labels must be 0 (plain) or 1 (rough); got {bad.tolist()}")
    return arr.astype(np.int64)


def _check_contact_ids(contact_ids, n: int) -> np.ndarray:
    arr = np.asarray(contact_ids)
    if arr.shape != (n,):
        raise ValueError(f"contact_ids must have shape ({n},), one per frame; got {arr.shape}")
    if not np.issubdtype(arr.dtype, np.integer):
        if np.issubdtype(arr.dtype, np.floating) and np.all(np.isfinite(arr)) and np.all(arr == np.round(arr)):
            return arr.astype(np.int64)
        raise TypeError(f"contact_ids must be integers; got dtype {arr.dtype}")
    return arr.astype(np.int64)


@dataclass(frozen=True)
class ContactDataset:
    """Palm images with their class and contact.

    ``images`` (N, 9, 11) uint8 readings with zero padding, ``labels`` (N,) 0 plain / 1 rough,
    ``contact_ids`` (N,) the contact each frame belongs to. Frames of one contact keep their
    temporal order. Every contact has a single label (checked).
    """

    images: np.ndarray
    labels: np.ndarray
    contact_ids: np.ndarray

    def __post_init__(self):
        images = check_images(self.images, "images")
        n = images.shape[0]
        labels = _check_labels(self.labels, n)
        ids = _check_contact_ids(self.contact_ids, n)
        uniq, inverse = np.unique(ids, return_inverse=True)
        lo = np.full(uniq.size, 2)
        hi = np.full(uniq.size, -1)
        np.minimum.at(lo, inverse, labels)
        np.maximum.at(hi, inverse, labels)
        if np.any(lo != hi):
            raise ValueError(f"contact {int(uniq[np.argmax(lo != hi)])} has frames of both classes; one label per contact")
        for name, arr in (("images", images), ("labels", labels), ("contact_ids", ids)):
            arr = np.array(arr, copy=True)  # read-only copies: the caller's arrays stay writable
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @classmethod
    def from_frames(cls, frames, labels, contact_ids, layout: PalmLayout | None = None) -> "ContactDataset":
        """Build a dataset from 48-taxel frames (N, 48) in channel order 96 … 143."""
        return cls(frames_to_images(frames, layout), labels, contact_ids)

    def __len__(self) -> int:
        return int(self.images.shape[0])

    @property
    def contacts(self) -> np.ndarray:
        """The contact ids, in order of first appearance."""
        _, first = np.unique(self.contact_ids, return_index=True)
        return self.contact_ids[np.sort(first)]

    @property
    def contact_labels(self) -> np.ndarray:
        """The label of each contact of :attr:`contacts`."""
        _, first = np.unique(self.contact_ids, return_index=True)
        return self.labels[np.sort(first)]

    def frames(self, layout: PalmLayout | None = None) -> np.ndarray:
        """The (N, 48) taxel readings in channel order 96 … 143."""
        return images_to_frames(self.images, layout)

    def select(self, contacts) -> "ContactDataset":
        """The frames of the given contact ids (all of them, in their original order)."""
        wanted = np.asarray(contacts)
        missing = np.setdiff1d(wanted, self.contact_ids)
        if missing.size:
            raise ValueError(f"contacts not in the dataset: {missing[:5].tolist()}")
        keep = np.isin(self.contact_ids, wanted)
        return ContactDataset(self.images[keep], self.labels[keep], self.contact_ids[keep])


def split_by_contact(data: ContactDataset, test_fraction: float = 0.2, seed: int | np.random.Generator = 0) -> tuple[ContactDataset, ContactDataset]:
    """Split into (train, test) by whole contacts, stratified by class.

    ``round(test_fraction * n_c)`` contacts of each class c go to the test set (at least one per
    class when ``test_fraction > 0``, and at least one stays in training), so no frame of a test
    contact is in the training set.

    >>> import numpy as np
    >>> d = ContactDataset(np.zeros((8, 9, 11), np.uint8), [0, 0, 0, 0, 1, 1, 1, 1], [1, 1, 2, 2, 3, 3, 4, 4])
    >>> tr, te = split_by_contact(d, 0.5, seed=0)
    >>> sorted(tr.contacts.tolist() + te.contacts.tolist()), te.contact_labels.tolist()
    ([1, 2, 3, 4], [0, 1])
    """
    if not isinstance(data, ContactDataset):
        raise TypeError(f"data must be a ContactDataset; got {type(data).__name__}")
    test_fraction = as_real(test_fraction, "test_fraction", low=0, high=1, low_open=True, high_open=True)
    rng = as_rng(seed)
    contacts, labels = data.contacts, data.contact_labels
    test = []
    for c in (0, 1):
        ids = contacts[labels == c]
        if ids.size < 2:
            raise ValueError(f"split_by_contact needs at least 2 {CLASSES[c]} contacts; got {ids.size}")
        n_test = min(max(1, int(round(test_fraction * ids.size))), ids.size - 1)
        test.extend(rng.choice(ids, size=n_test, replace=False).tolist())
    test = np.sort(np.array(test))
    return data.select(np.setdiff1d(contacts, test)), data.select(test)


def segment_contacts(frames, norm_threshold: float = 15.0, min_length: int = 15) -> np.ndarray:
    """Cut a raw palm stream (T, 48) into contacts: [start, stop) index pairs, shape (K, 2).

    A contact starts when the Euclidean norm of the 48 readings rises above ``norm_threshold`` and
    stops at the first frame where it falls below; it is kept if it lasts more than ``min_length``
    frames. Defaults (15, 15) are those of the original implementation's ground-truth extraction.

    >>> s = np.zeros((40, 48)); s[5:25, 3] = 40; s[30:33, 3] = 40      # one contact, one blip
    >>> segment_contacts(s).tolist()
    [[5, 25]]
    """
    frames = as_array(frames, ("T", N_TAXELS), "frames")
    norm_threshold = as_real(norm_threshold, "norm_threshold", low=0, low_open=True)
    min_length = as_count(min_length, "min_length", minimum=0)
    on = np.linalg.norm(frames, axis=1) > norm_threshold
    edges = np.diff(np.concatenate([[0], on.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    keep = stops - starts > min_length
    return np.stack([starts[keep], stops[keep]], axis=1).astype(np.int64).reshape(-1, 2)


# --------------------------------------------------------------------------------------------
# skin-log files
# --------------------------------------------------------------------------------------------

_LABEL_WORDS = {"0": 0, "1": 1, "plain": 0, "rough": 1}


def _parse_csv(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    ids, labels, frames = [], [], []
    n_fields = 2 + N_TAXELS
    with open(path, newline="") as fh:
        for lineno, row in enumerate(csv.reader(fh), start=1):
            if not row or not "".join(row).strip() or row[0].lstrip().startswith("#"):
                continue
            if row[0].strip().lower() == "contact_id":
                if frames:
                    raise ValueError(f"{path}:{lineno}: header line after data lines")
                continue
            if len(row) != n_fields:
                raise ValueError(
                    f"{path}:{lineno}: expected {n_fields} comma-separated fields "
                    f"(contact_id, label, {N_TAXELS} taxel readings); got {len(row)}"
                )
            try:
                cid = int(row[0])
            except ValueError:
                raise ValueError(f"{path}:{lineno}: contact_id must be an integer; got {row[0]!r}") from None
            word = row[1].strip().lower()
            if word not in _LABEL_WORDS:
                raise ValueError(f"{path}:{lineno}: label must be 0/plain or 1/rough; got {row[1]!r}")
            try:
                values = [float(v) for v in row[2:]]
            except ValueError as err:
                raise ValueError(f"{path}:{lineno}: taxel readings must be numbers ({err})") from None
            bad = [v for v in values if not (0.0 <= v <= 255.0)]  # also catches NaN
            if bad:
                raise ValueError(f"{path}:{lineno}: taxel readings must be in [0, 255]; got {bad[0]}")
            ids.append(cid)
            labels.append(_LABEL_WORDS[word])
            frames.append(values)
    if not frames:
        raise ValueError(f"{path}: no data lines")
    return np.array(frames), np.array(labels), np.array(ids)


def read_skin_log(path, layout: PalmLayout | None = None) -> ContactDataset:
    """Read a palm skin log (``.csv`` or ``.npz``, layouts in the module docstring).

    ``layout`` says which hand recorded the frames (default: the left palm). Errors name the file
    and, for CSV, the line.
    """
    path = Path(os.fspath(path))
    suffix = path.suffix.lower()
    if suffix not in (".csv", ".npz"):
        raise ValueError(f"skin log must be a .csv or .npz file; got {path.name!r}")
    if not path.exists():
        raise FileNotFoundError(f"skin log {path} not found")
    if suffix == ".csv":
        frames, labels, ids = _parse_csv(path)
    else:
        with np.load(path, allow_pickle=False) as npz:
            missing = {"frames", "labels", "contact_ids"} - set(npz.files)
            if missing:
                raise ValueError(f"{path}: missing arrays {sorted(missing)}; expected frames, labels, contact_ids")
            frames, labels, ids = npz["frames"], npz["labels"], npz["contact_ids"]
    try:
        return ContactDataset.from_frames(frames, labels, ids, layout)
    except (TypeError, ValueError) as err:
        raise type(err)(f"{path}: {err}") from None


def write_skin_log(path, data: ContactDataset, layout: PalmLayout | None = None) -> Path:
    """Write ``data`` as a ``.csv`` or ``.npz`` skin log readable by :func:`read_skin_log`."""
    if not isinstance(data, ContactDataset):
        raise TypeError(f"data must be a ContactDataset; got {type(data).__name__}")
    path = Path(os.fspath(path))
    frames = data.frames(layout)
    if path.suffix.lower() == ".npz":
        np.savez_compressed(path, frames=frames, labels=data.labels, contact_ids=data.contact_ids)
    elif path.suffix.lower() == ".csv":
        with open(path, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(["contact_id", "label", *(f"t{k}" for k in range(N_TAXELS))])
            for cid, lab, row in zip(data.contact_ids, data.labels, frames):
                writer.writerow([int(cid), CLASSES[lab], *row.tolist()])
    else:
        raise ValueError(f"skin log must be a .csv or .npz file; got {path.name!r}")
    return path
