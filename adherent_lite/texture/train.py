"""Training and evaluation of the rock-texture classifier (thesis Appendix A, Fig. A.4).

Taught in ``book/A1_texture_classification.ipynb``.

Training follows thesis §A: Adam, minibatches of 32 frames, 25 epochs, binary cross-entropy on the
sigmoid output. The frames are treated independently (no temporal model), as in the thesis. The
validation frames used for the training curves come from contacts held out of training
(:func:`adherent_lite.texture.split_by_contact`).

Metrics (:func:`evaluate`): frame accuracy overall and per class, the 2×2 confusion matrix, and the
per-contact accuracy plotted in Fig. A.4. Two "overall accuracies" exist for a contact dataset: the
fraction of all test frames classified correctly (what the original implementation prints) and the
mean of the per-contact accuracies (how the Fig. A.4 caption describes the 78 %); they coincide
when all contacts have the same length. :func:`accuracy` returns the first.

Determinism: training runs under ``torch.random.fork_rng`` seeded with ``seed`` (the caller's
global torch RNG is untouched), with deterministic algorithms and one intra-op thread (this net is
too small to gain from more); the previous settings are restored afterwards. Same seed, same
weights.

>>> from adherent_lite.texture import synthetic_contacts
>>> net = train_classifier(synthetic_contacts(n_per_class=4, seed=0, frames_per_contact=(16, 16)), epochs=1)
>>> net.history.epochs, len(net.history.val_accuracy)
(1, 1)
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from adherent_lite.checks import as_count, as_real, int_seed
from adherent_lite.nn_scratch import minibatch_indices
from adherent_lite.texture.dataset import ContactDataset, split_by_contact
from adherent_lite.texture.layout import check_images
from adherent_lite.texture.model import TextureNet


@dataclass
class TrainingHistory:
    """What :func:`train_classifier` recorded, one entry per epoch (after the epoch).

    ``train_loss`` / ``train_accuracy`` are averaged over the minibatches of the epoch while the
    weights move (train mode, dropout on; what Keras reports), ``val_loss`` / ``val_accuracy`` are
    evaluated after the epoch in eval mode on the held-out contacts. ``train_contacts`` /
    ``val_contacts`` are the contact ids of the split; ``wall_time`` is in seconds.
    """

    epochs: int = 0
    train_loss: list[float] = field(default_factory=list)
    train_accuracy: list[float] = field(default_factory=list)
    val_loss: list[float] = field(default_factory=list)
    val_accuracy: list[float] = field(default_factory=list)
    train_contacts: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    val_contacts: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    wall_time: float = 0.0


@contextlib.contextmanager
def _deterministic_torch(seed: int, threads: int = 1):
    """Seeded, deterministic, single-threaded torch; restores the caller's global state."""
    old_threads = torch.get_num_threads()
    old_det = torch.are_deterministic_algorithms_enabled()
    old_warn = torch.is_deterministic_algorithms_warn_only_enabled()
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        torch.set_num_threads(threads)
        torch.use_deterministic_algorithms(True)
        try:
            yield
        finally:
            torch.use_deterministic_algorithms(old_det, warn_only=old_warn)
            torch.set_num_threads(old_threads)


def _check_data(data, name: str = "data") -> ContactDataset:
    if not isinstance(data, ContactDataset):
        raise TypeError(f"{name} must be a ContactDataset (e.g. from synthetic_contacts or read_skin_log); got {type(data).__name__}")
    return data


def _check_model(model) -> TextureNet:
    if not isinstance(model, TextureNet):
        raise TypeError(f"model must be a TextureNet (from train_classifier); got {type(model).__name__}")
    return model


def _loss_and_accuracy(model: TextureNet, x: torch.Tensor, y: torch.Tensor, batch: int = 4096) -> tuple[float, float]:
    loss_fn = nn.BCEWithLogitsLoss(reduction="sum")
    total, correct = 0.0, 0
    with torch.no_grad():
        for i in range(0, x.shape[0], batch):
            z = model.logits(x[i : i + batch])
            total += float(loss_fn(z, y[i : i + batch]))
            correct += int(((z > 0).to(y.dtype) == y[i : i + batch]).sum())
    return total / x.shape[0], correct / x.shape[0]


def train_classifier(
    data: ContactDataset,
    seed: int | np.random.Generator = 0,
    *,
    epochs: int = 25,
    batch_size: int = 32,
    lr: float = 1e-3,
    val_fraction: float = 0.15,
    width_divisor: int = 32,
    progress: bool = False,
) -> TextureNet:
    """Train the thesis §A classifier on ``data``; returns the network in eval mode.

    Defaults as in thesis §A: Adam (learning rate ``lr``, Keras' default 1e-3), batches of 32,
    25 epochs, the network of :class:`TextureNet` scaled by 32. A stratified ``val_fraction`` of
    the *contacts* is held out of training for the validation curves (``val_fraction=0`` trains on
    everything and records no validation curve). The returned module carries ``.history``, a
    :class:`TrainingHistory`. A minibatch of a single frame (possible at the end of an epoch) is
    skipped, since batch normalization needs two samples. ``progress=True`` shows a tqdm bar. ``seed``:
    an int (torch and the splits are seeded with it) or a Generator (one integer is drawn from it).
    """
    data = _check_data(data)
    seed = int_seed(seed)
    epochs = as_count(epochs, "epochs")
    batch_size = as_count(batch_size, "batch_size", minimum=2)
    lr = as_real(lr, "lr", low=0, low_open=True)
    val_fraction = as_real(val_fraction, "val_fraction", low=0, high=1, high_open=True)
    if val_fraction > 0:
        train_set, val_set = split_by_contact(data, val_fraction, seed=seed)
    else:
        train_set, val_set = data, None
    if len(train_set) < 2:
        raise ValueError(f"training needs at least 2 frames; got {len(train_set)}")
    x = torch.from_numpy(train_set.images.astype(np.float32))
    y = torch.from_numpy(train_set.labels.astype(np.float32))
    if val_set is not None:
        xv = torch.from_numpy(val_set.images.astype(np.float32))
        yv = torch.from_numpy(val_set.labels.astype(np.float32))
    hist = TrainingHistory(
        train_contacts=train_set.contacts.copy(),
        val_contacts=val_set.contacts.copy() if val_set is not None else np.zeros(0, dtype=np.int64),
    )
    epoch_iter = range(epochs)
    if progress:
        from tqdm.auto import tqdm

        epoch_iter = tqdm(epoch_iter, desc="train", unit="epoch")

    start = time.perf_counter()
    with _deterministic_torch(seed):
        model = TextureNet(width_divisor=width_divisor)
        optimizer = torch.optim.Adam(model.parameters(), lr=lr)
        loss_fn = nn.BCEWithLogitsLoss()
        batches = minibatch_indices(len(train_set), batch_size, seed=seed)
        for _ in epoch_iter:
            model.train()
            loss_sum, n_correct, n_seen = 0.0, 0, 0
            for idx in next(batches):
                if idx.size < 2:
                    continue
                idx = torch.from_numpy(idx)
                optimizer.zero_grad(set_to_none=True)
                z = model.logits(x[idx])
                loss = loss_fn(z, y[idx])
                loss.backward()
                optimizer.step()
                loss_sum += float(loss.detach()) * idx.numel()
                n_correct += int(((z.detach() > 0).to(y.dtype) == y[idx]).sum())
                n_seen += idx.numel()
            model.eval()
            hist.train_loss.append(loss_sum / n_seen)
            hist.train_accuracy.append(n_correct / n_seen)
            if val_set is not None:
                vl, va = _loss_and_accuracy(model, xv, yv)
                hist.val_loss.append(vl)
                hist.val_accuracy.append(va)
            hist.epochs += 1
    hist.wall_time = time.perf_counter() - start
    model.history = hist
    return model.eval()


def predict_proba(model: TextureNet, images) -> np.ndarray:
    """Probability of *rough* for each palm image (N, 9, 11) with readings in [0, 255]."""
    model = _check_model(model)
    images = check_images(images, "images")
    was_training = model.training
    model.eval()
    try:
        with torch.no_grad():
            return model(torch.from_numpy(images.astype(np.float32))).numpy().astype(np.float64)
    finally:
        model.train(was_training)


def predict(model: TextureNet, images, threshold: float = 0.5) -> np.ndarray:
    """Predicted class (0 plain, 1 rough) of each image: probability of rough > ``threshold``."""
    threshold = as_real(threshold, "threshold", low=0, high=1, low_open=True, high_open=True)
    return (predict_proba(model, images) > threshold).astype(np.int64)


def confusion_matrix(labels, predictions) -> np.ndarray:
    """2×2 counts: row = true class (0 plain, 1 rough), column = predicted class.

    >>> confusion_matrix([0, 0, 1, 1, 1], [0, 1, 1, 1, 0]).tolist()
    [[1, 1], [1, 2]]
    """
    labels, predictions = np.asarray(labels), np.asarray(predictions)
    if labels.shape != predictions.shape or labels.ndim != 1:
        raise ValueError(f"labels and predictions must be 1D of the same length; got {labels.shape} and {predictions.shape}")
    for name, arr in (("labels", labels), ("predictions", predictions)):
        if not np.isin(arr, (0, 1)).all():
            raise ValueError(f"{name} must be 0 or 1")
    cm = np.zeros((2, 2), dtype=np.int64)
    np.add.at(cm, (labels.astype(np.int64), predictions.astype(np.int64)), 1)
    return cm


@dataclass(frozen=True)
class Metrics:
    """Performance of a classifier on a contact dataset (thesis Fig. A.4).

    ``accuracy``: fraction of frames classified correctly; ``per_class_accuracy[c]``: the same
    over the frames of class c (recall); ``confusion``: :func:`confusion_matrix`;
    ``contacts`` / ``contact_labels`` / ``contact_accuracy``: per-contact id, class and fraction
    of its frames classified correctly; ``mean_contact_accuracy``: their average (the Fig. A.4
    caption's definition); ``predictions``: predicted class of every frame, in dataset order.
    """

    accuracy: float
    per_class_accuracy: np.ndarray
    confusion: np.ndarray
    contacts: np.ndarray
    contact_labels: np.ndarray
    contact_accuracy: np.ndarray
    mean_contact_accuracy: float
    predictions: np.ndarray


def evaluate(model: TextureNet, data: ContactDataset, threshold: float = 0.5) -> Metrics:
    """Frame-, class- and contact-level accuracy of ``model`` on ``data`` (Fig. A.4)."""
    data = _check_data(data)
    pred = predict(model, data.images, threshold)
    correct = pred == data.labels
    cm = confusion_matrix(data.labels, pred)
    with np.errstate(invalid="ignore", divide="ignore"):
        per_class = np.diag(cm) / cm.sum(axis=1)
    contacts = data.contacts
    contact_acc = np.array([correct[data.contact_ids == c].mean() for c in contacts])
    return Metrics(
        accuracy=float(correct.mean()),
        per_class_accuracy=per_class,
        confusion=cm,
        contacts=contacts,
        contact_labels=data.contact_labels,
        contact_accuracy=contact_acc,
        mean_contact_accuracy=float(contact_acc.mean()),
        predictions=pred,
    )


def accuracy(model: TextureNet, data: ContactDataset) -> float:
    """Fraction of the frames of ``data`` that ``model`` classifies correctly, in [0, 1]."""
    return evaluate(model, data).accuracy


def inference_time_per_image(model: TextureNet, images, max_images: int = 500) -> float:
    """Median wall time (s) to classify one palm image at a time, as the robot does online.

    Runs single-image forward passes on (up to ``max_images`` of) ``images``, after a warm-up,
    under the one-thread setting used for training, and returns the median.
    """
    model = _check_model(model)
    images = check_images(images, "images")[: as_count(max_images, "max_images")]
    x = torch.from_numpy(images.astype(np.float32))
    was_training = model.training
    model.eval()
    times = []
    try:
        with _deterministic_torch(0), torch.no_grad():
            for _ in range(10):
                model(x[:1])
            for i in range(x.shape[0]):
                t0 = time.perf_counter()
                model(x[i : i + 1])
                times.append(time.perf_counter() - t0)
    finally:
        model.train(was_training)
    return float(np.median(times))
