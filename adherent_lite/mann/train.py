"""Training the MANN (thesis §5.5): MSE regression on z-scored features with AdamW and cosine warm
restarts (AdamWR, Loshchilov & Hutter 2017).

Taught in ``book/08_mann.ipynb``.

Settings of the thesis: learning rate η = 1e-4, weight decay λ = 2.5e-3, restarts T_i = 10
epochs with T_mul = 2, minibatches of 32 random samples, 150 epochs, dropout keep 0.7 (in the model).

* **Weight decay is applied.** The original code configured it but never applied it; here it is
  torch's decoupled AdamW decay, θ ← θ − η_t λ θ at every step (η_t the scheduled learning rate, so
  the decay restarts with it, as in AdamWR). Note torch multiplies λ by η_t: the per-step shrink is
  η_t λ = 2.5e-7 at the start of a cycle.
* **Schedule.** ``torch.optim.lr_scheduler.CosineAnnealingWarmRestarts(T_0=10, T_mult=2)``,
  stepped after every minibatch with the fractional epoch, so the learning rate follows the cosine
  within an epoch and restarts at epochs 10, 30, 70, 150.
* **Statistics.** z-score mean and std come from the training arrays only (never the test split)
  and are stored in the model (:meth:`MANN.set_normalization`).
* **Checkpoints and resume.** With ``out_dir`` every epoch writes ``checkpoint.pt`` atomically
  (a temporary file, then ``os.replace``): model, optimizer, scheduler, epoch, history and both
  random states (numpy batch order, torch dropout). ``resume=True`` continues from it and gives the
  same weights as an uninterrupted run with the same seed.
* **Input noise (ours, off by default).** An autoregressive generator feeds the network its own
  outputs, which are never exactly on the data; a network that saw only clean inputs has no reason
  to pull a perturbed state back (the synthetic data's standing is perfectly still: one point that
  a slightly wrong prediction leaves for good). With ``input_noise`` σ > 0 every minibatch gets
  N(0, σ²) noise, in z-scored units, on the chosen input columns (``adherent-lite train-mann
  --input-noise SIGMA --noise-on joints|velocities|all``: the joint state s_{i−1}, ṡ_{i−1}, the
  velocities ṡ_{i−1} alone, or every input), the targets stay clean: the network
  learns to map a nearby state to the data's next one (denoising; the noise is part of a
  checkpoint, so a resume must use the same). With residual joint outputs (``mann.model``) the
  target change is measured from the noisy posture, s_i − (s_{i−1} + n): the network learns to
  take a perturbed posture back to the data's next one. (Residual outputs without noise drift: the
  network never saw a posture off the data, so its small errors add up; measured: the knees
  folded to −120° within 8 s of slow walking.) Measured on the stop: no noise tried made the
  generator stop; closed-loop fine-tuning did (``mann.rollout``; ``mann.stopping``, "Why a one-step
  model does not stop").
* **Shared joint scales (ours, off by default).** z-scoring each feature by its own std makes a
  joint the synthetic data barely moves (the neck: std 0.3°) a giant in the loss and in the input:
  a held-out real CMU clip, whose neck moves 10°, arrives 30–70 std away and the network's output is
  garbage (measured: z-scored MSE 63 on the CMU test clips against 0.02 on the synthetic ones). With
  ``x_std_groups`` / ``y_std_groups`` the joint positions and the joint velocities each share one
  scale, the mean of their per-joint stds (as the PFNN code of Holden et al. 2017 does;
  ``adherent-lite train-mann --shared-joint-std``). Measured, 10 epochs on the same data: the
  z-scored test MSE falls to 0.35, but the one-step joint RMSE on the held-out CMU walks does not
  improve (7.7° and 8.9° with shared scales and velocity noise, 5.7° and 8.0° per feature;
  persistence 1.5° and 1.2°): most of that fall is the scale itself, not generalization.
* **Determinism.** torch runs under ``torch.random.fork_rng`` seeded from ``seed`` with one intra-op
  thread (the caller's global state is restored), the batch order comes from
  :func:`adherent_lite.checks.as_rng` (``seed``).

>>> import numpy as np
>>> X, Y = np.random.default_rng(0).normal(size=(64, 6)), np.zeros((64, 2))
>>> net = train_mann(X, Y, epochs=1, n_experts=2, hidden=(8, 8), gating_hidden=(4, 4))
>>> net.history.epochs, net.n_experts
(1, 2)
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from adherent_lite.atomic_files import atomic_torch_save
from adherent_lite.budget import budget
from adherent_lite.checks import as_count, as_finite_array, as_real, as_rng, int_seed
from adherent_lite.mann.model import MANN, check_features

LR, WEIGHT_DECAY, T_0, T_MULT, BATCH_SIZE = 1e-4, 2.5e-3, 10, 2, 32
CHECKPOINT = "checkpoint.pt"


@dataclass
class TrainingHistory:
    """Per epoch (after it): ``train_loss`` (mean MSE of the minibatches while the weights move,
    dropout on), ``val_loss`` (eval mode, on the validation arrays if given), ``lr`` (at the epoch's
    end); ``wall_time`` in seconds summed over all sessions of a resumed run."""

    epochs: int = 0
    train_loss: list = field(default_factory=list)
    val_loss: list = field(default_factory=list)
    lr: list = field(default_factory=list)
    wall_time: float = 0.0


def make_optimizer(model: torch.nn.Module, lr: float = LR, weight_decay: float = WEIGHT_DECAY) -> torch.optim.AdamW:
    """AdamW over all parameters with decoupled weight decay ``weight_decay`` (thesis λ = 2.5e-3)."""
    return torch.optim.AdamW(model.parameters(), lr=as_real(lr, "lr", low=0, low_open=True),
                             weight_decay=as_real(weight_decay, "weight_decay", low=0))


def make_scheduler(optimizer, T_0: int = T_0, T_mult: int = T_MULT):
    """Cosine annealing with warm restarts, restart periods T_0, T_0·T_mult, … epochs (thesis 10, 2)."""
    return torch.optim.lr_scheduler.CosineAnnealingWarmRestarts(optimizer, T_0=as_count(T_0, "T_0"),
                                                                T_mult=as_count(T_mult, "T_mult"))


def normalization(X: np.ndarray, Y: np.ndarray, x_groups=(), y_groups=()) -> tuple[np.ndarray, ...]:
    """(x_mean, x_std, y_mean, y_std) of the training arrays (population std). Within each group of
    columns in ``x_groups`` / ``y_groups`` (sequences of index arrays) the std is replaced by the
    group's mean std (module docstring, "Shared joint scales")."""
    out = [X.mean(0), X.std(0), Y.mean(0), Y.std(0)]
    for std, groups in ((out[1], x_groups), (out[3], y_groups)):
        for columns in groups:
            std[np.asarray(columns)] = std[np.asarray(columns)].mean()
    return tuple(out)


@contextlib.contextmanager
def seeded_torch(seed: int):
    """torch seeded with ``seed`` and one intra-op thread inside the block; the caller's random state
    and thread count are restored after (the determinism of the trainings here)."""
    threads = torch.get_num_threads()
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        torch.set_num_threads(1)
        try:
            yield
        finally:
            torch.set_num_threads(threads)


def _fingerprint(X: np.ndarray, Y: np.ndarray) -> list:
    idx = np.linspace(0, X.shape[0] - 1, 16).astype(int)
    return [list(X.shape), list(Y.shape), float(X[idx].sum()), float(Y[idx].sum())]


def _mse(model: MANN, x: torch.Tensor, y: torch.Tensor, batch: int = 4096) -> float:
    model.eval()
    total = 0.0
    with torch.no_grad():
        for i in range(0, x.shape[0], batch):
            total += float(((model(x[i:i + batch]) - y[i:i + batch]) ** 2).sum())
    return total / (x.shape[0] * y.shape[1])


def train_mann(X_train, Y_train, X_val=None, Y_val=None, *, epochs: int | None = None, out_dir=None,
               resume: bool = False, seed: int = 0, batch_size: int = BATCH_SIZE, lr: float = LR,
               weight_decay: float = WEIGHT_DECAY, T_0: int = T_0, T_mult: int = T_MULT,
               input_noise: float = 0.0, noise_columns=None, x_std_groups=(), y_std_groups=(),
               progress: bool | None = None, metadata: dict | None = None, **architecture) -> MANN:
    """Train a :class:`MANN` on physical-unit features (X (N, n), Y (N, m), e.g. from
    ``build_features``) and return it in eval mode with ``.history`` (:class:`TrainingHistory`).

    ``epochs`` defaults to ``budget(default=3, full=150)``. ``architecture`` goes to :class:`MANN`
    (``n_experts``, ``hidden``, ``gating_hidden``, ``keep_prob``, ``gating_indices``; sizes come from
    the arrays). ``out_dir``: folder for ``checkpoint.pt`` (written after every epoch); ``resume``
    continues from it (the architecture and data must be the same; ValueError otherwise).
    ``progress``: tqdm bar (None: only on a terminal or notebook). ``metadata`` is stored with
    the model (provenance).

    ``input_noise`` σ (default 0, the thesis' recipe): Gaussian noise of std σ, in z-scored units,
    added to the input columns ``noise_columns`` (default all) of every minibatch, the targets
    left clean (see the module docstring, "Input noise"). ``x_std_groups`` / ``y_std_groups``:
    groups of input / output columns that share one z-score scale (default none, the thesis'
    per-feature scales; see :func:`normalization`).
    """
    from tqdm.auto import tqdm

    X_train = as_finite_array(X_train, "X_train", ndim=(2,))
    Y_train = as_finite_array(Y_train, "Y_train", ndim=(2,))
    if X_train.shape[0] < 2 or Y_train.shape[0] != X_train.shape[0]:
        raise ValueError(f"X_train and Y_train must have the same number (>= 2) of rows; got {X_train.shape[0]} "
                         f"and {Y_train.shape[0]}")
    has_val = X_val is not None
    if has_val:
        X_val = check_features(X_val, X_train.shape[1], "X_val")
        Y_val = check_features(Y_val, Y_train.shape[1], "Y_val")
        if X_val.shape[0] != Y_val.shape[0]:
            raise ValueError("X_val and Y_val must have the same number of rows")
    epochs = as_count(budget(default=3, full=150) if epochs is None else epochs, "epochs")
    input_noise = as_real(input_noise, "input_noise", low=0.0)
    columns = np.arange(X_train.shape[1]) if noise_columns is None else np.unique(
        as_finite_array(noise_columns, "noise_columns", ndim=(1,)).astype(int))
    if columns.size == 0 or columns[0] < 0 or columns[-1] >= X_train.shape[1]:
        raise ValueError(f"noise_columns must be column indices of X_train (0 … {X_train.shape[1] - 1})")
    recipe = {"input_noise": input_noise, "noise_columns": columns.tolist()} if input_noise > 0 else {}
    groups = {}
    for name, value, width in (("x_std_groups", x_std_groups, X_train.shape[1]),
                               ("y_std_groups", y_std_groups, Y_train.shape[1])):
        checked = [np.asarray(g, dtype=int) for g in value]
        if any(g.ndim != 1 or g.size == 0 or g.min() < 0 or g.max() >= width for g in checked):
            raise ValueError(f"{name} must be non-empty arrays of column indices (0 … {width - 1})")
        if checked:
            groups[name] = [g.tolist() for g in checked]
    recipe.update(groups)  # departures from the thesis' recipe: in the checkpoint and the metadata
    batch_size = as_count(batch_size, "batch_size")
    seed = int_seed(seed)
    rng = as_rng(seed)
    ckpt_path = None if out_dir is None else Path(out_dir) / CHECKPOINT
    if resume and (ckpt_path is None or not ckpt_path.exists()):
        raise FileNotFoundError(f"resume=True needs a checkpoint; {ckpt_path} does not exist")
    with seeded_torch(seed):
        model = MANN(input_size=X_train.shape[1], output_size=Y_train.shape[1], **architecture)
        Y_fit = model.residual_target(X_train, Y_train)  # Y itself unless the architecture has residual outputs
        model.set_normalization(*normalization(X_train, Y_fit, groups.get("x_std_groups", ()),
                                               groups.get("y_std_groups", ())))
        optimizer = make_optimizer(model, lr, weight_decay)
        scheduler = make_scheduler(optimizer, T_0, T_mult)
        history = TrainingHistory()
        fingerprint = _fingerprint(X_train, Y_train)
        if resume:
            ckpt = torch.load(ckpt_path, map_location="cpu", weights_only=False)
            if ckpt["config"] != model.config or ckpt["data"] != fingerprint or ckpt.get("recipe", {}) != recipe:
                raise ValueError(f"{ckpt_path} was written for another architecture or training data; "
                                 f"saved config {ckpt['config']}, this run {model.config}")
            model.load_state_dict(ckpt["model"])
            optimizer.load_state_dict(ckpt["optimizer"])
            scheduler.load_state_dict(ckpt["scheduler"])
            history = TrainingHistory(**ckpt["history"])
            rng.bit_generator.state = ckpt["numpy_rng"]
            torch.set_rng_state(ckpt["torch_rng"])
        x = (torch.from_numpy(X_train.astype(np.float32)) - model.x_mean) / model.x_std
        y = (torch.from_numpy(Y_fit.astype(np.float32)) - model.y_mean) / model.y_std
        if has_val:
            xv = (torch.from_numpy(X_val.astype(np.float32)) - model.x_mean) / model.x_std
            yv = (torch.from_numpy(model.residual_target(X_val, Y_val).astype(np.float32)) - model.y_mean) / model.y_std
        n_batches = -(-x.shape[0] // batch_size)
        noisy = torch.from_numpy(columns) if input_noise > 0 else None
        # a residual output measures its change from the input the network sees: with noise on that
        # input, from the noisy value, so y_z of the output moves by -noise_z * x_std / y_std
        shift = None
        if noisy is not None:
            pairs = np.asarray(model.config.get("residual", np.zeros((0, 2))), dtype=int).reshape(-1, 2)
            where = {int(c): i for i, c in enumerate(columns)}
            pairs = np.array([p for p in pairs if p[1] in where], dtype=int).reshape(-1, 2)
            if len(pairs):
                shift = (torch.from_numpy(pairs[:, 0]), torch.tensor([where[int(c)] for c in pairs[:, 1]]),
                         model.x_std[pairs[:, 1]] / model.y_std[pairs[:, 0]])
        for epoch in range(history.epochs, epochs):
            start = time.perf_counter()
            model.train()
            order = torch.from_numpy(rng.permutation(x.shape[0]))
            total = 0.0
            bar = tqdm(range(n_batches), desc=f"epoch {epoch + 1}/{epochs}", unit="batch", leave=False,
                       disable=None if progress is None else not progress)
            for b in bar:
                idx = order[b * batch_size:(b + 1) * batch_size]
                optimizer.zero_grad(set_to_none=True)
                xb, yb = x[idx], y[idx]
                if noisy is not None:
                    noise = input_noise * torch.randn(len(idx), len(noisy))
                    xb[:, noisy] += noise
                    if shift is not None:
                        yb[:, shift[0]] -= noise[:, shift[1]] * shift[2]
                loss = torch.mean((model(xb) - yb) ** 2)
                loss.backward()
                optimizer.step()
                scheduler.step(epoch + (b + 1) / n_batches)
                total += float(loss.detach()) * idx.numel()
            history.train_loss.append(total / x.shape[0])
            history.val_loss.append(_mse(model, xv, yv) if has_val else float("nan"))
            history.lr.append(optimizer.param_groups[0]["lr"])
            history.epochs = epoch + 1
            history.wall_time += time.perf_counter() - start
            if ckpt_path is not None:
                ckpt_path.parent.mkdir(parents=True, exist_ok=True)
                atomic_torch_save({"config": model.config, "data": fingerprint, "model": model.state_dict(),
                              "optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict(),
                              "history": asdict(history), "numpy_rng": rng.bit_generator.state,
                              "torch_rng": torch.get_rng_state(), "seed": seed, "recipe": recipe}, ckpt_path)
    model.history = history
    model.metadata = {"history": asdict(history), "epochs": history.epochs, "seed": seed, "wall_time_s": round(history.wall_time, 1),
                      "batch_size": batch_size, "lr": lr, "weight_decay": weight_decay, "T_0": T_0,
                      "T_mult": T_mult, "n_train": int(X_train.shape[0]), **recipe, **dict(metadata or {})}
    return model.eval()


def model_from_checkpoint(path) -> MANN:
    """The MANN (eval mode, with ``.history`` and ``.metadata``) of a training ``checkpoint.pt``, e.g.
    to export a run that is still going or was stopped."""
    ckpt = torch.load(Path(path), map_location="cpu", weights_only=False)
    model = MANN(**ckpt["config"])
    model.load_state_dict(ckpt["model"])
    model.history = TrainingHistory(**ckpt["history"])
    model.metadata = {"epochs": model.history.epochs, "seed": ckpt["seed"],
                      "wall_time_s": round(model.history.wall_time, 1)}
    return model.eval()


def standing_posture(X) -> np.ndarray:
    """Median joint posture s_{i−1} of the input rows where the robot stands (current ground speed
    < 2 cm/s, joint speeds < 0.1 rad/s), the generator's starting posture; the median of all rows
    when none stands. The layout (with or without the crouching head block) follows X's width."""
    from adherent_lite.mann.features import CURRENT, HEAD_LAYOUT, LAYOUT

    X = as_finite_array(X, "X", ndim=(2,))
    layout = HEAD_LAYOUT if X.shape[1] == HEAD_LAYOUT.input_size else LAYOUT
    check_features(X, layout.input_size, "X")
    speed = np.hypot(*layout.points(X[:, layout.x["V"]])[:, CURRENT].T)
    still = (speed < 0.02) & (np.abs(X[:, layout.x["s_dot_prev"]]).max(1) < 0.1)
    return np.median(X[still if still.any() else slice(None), layout.x["s_prev"]], axis=0)


def _read_features(path) -> dict:
    """X_train, Y_train (and X_test, Y_test when present) from a features file or a MannDataset file."""
    with np.load(path) as data:
        if "test" in data:
            test = data["test"].astype(bool)
            return {"X_train": data["X"][~test], "Y_train": data["Y"][~test], "X_test": data["X"][test],
                    "Y_test": data["Y"][test]}
        return {k: data[k] for k in ("X_train", "Y_train", "X_test", "Y_test") if k in data}


def train_mann_main(argv=None) -> int:
    """``adherent-lite train-mann``: train the MANN on a features file, checkpointing in --out."""
    import argparse
    import json
    import sys

    from adherent_lite.mann.columns import joint_residual, joint_std_groups, noise_columns

    parser = argparse.ArgumentParser(prog="adherent-lite train-mann", description=train_mann_main.__doc__)
    parser.add_argument("--data", default=None, help=".npz of unnormalized Eq. 5.4.1/5.4.2 features: X_train, "
                        "Y_train (optionally X_test, Y_test), or a MannDataset file (X, Y, test); default: "
                        "build_dataset(seed=--data-seed, scale=--scale) of adherent_lite.mann.dataset")
    parser.add_argument("--scale", type=float, default=1.0, help="dataset scale when --data is not given")
    parser.add_argument("--crouching", action="store_true", help="when --data is not given: the crouching "
                        "dataset (upright + Table 6.1 crouched clips, head features: 161 inputs, 113 outputs)")
    parser.add_argument("--data-seed", type=int, default=0, help="dataset seed when --data is not given")
    parser.add_argument("--out", required=True, help="run folder: checkpoint.pt, mann.pt, history.json")
    parser.add_argument("--epochs", type=int, default=None, help="default: budget(default=3, full=150)")
    parser.add_argument("--experts", type=int, default=4, help="K (thesis 4)")
    parser.add_argument("--batch-size", type=int, default=BATCH_SIZE)
    parser.add_argument("--lr", type=float, default=LR)
    parser.add_argument("--stride", type=int, default=1, help="train on every STRIDE-th sample (60 Hz neighbours "
                        "are near-duplicates)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--input-noise", type=float, default=0.0, metavar="SIGMA",
                        help="std (z-scored units) of the noise on the inputs chosen by --noise-on "
                        "(default 0: the thesis' recipe; see the module docstring)")
    parser.add_argument("--noise-on", choices=("joints", "velocities", "all"), default="joints",
                        help="the inputs --input-noise perturbs: the joint state s_{i-1}, s_dot_{i-1}, the joint "
                        "velocities s_dot_{i-1} only, or every input")
    parser.add_argument("--shared-joint-std", action="store_true",
                        help="one z-score scale for all joint positions and one for all joint velocities, in "
                        "the input and the output (default: per feature, the thesis'; see the module docstring)")
    parser.add_argument("--residual-joints", action="store_true",
                        help="the network predicts the change of the joint positions s_i - s_{i-1} (default: s_i, "
                        "the thesis'; see adherent_lite.mann.model)")
    parser.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.pt")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    if args.data is None:
        from adherent_lite.mann.dataset import build_dataset

        scale = args.scale
        ds = build_dataset(seed=args.data_seed, scale=scale, crouching=args.crouching, progress=not args.quiet)
        (X_train, Y_train), (X_test, Y_test) = ds.split("train"), ds.split("test")
        arrays = {"X_train": X_train, "Y_train": Y_train, "X_test": X_test, "Y_test": Y_test}
        args.data = f"build_dataset(seed={args.data_seed}, scale={scale:g}{', crouching=True' if args.crouching else ''})"
    else:
        arrays = _read_features(args.data)
    stride = as_count(args.stride, "--stride")
    start = time.perf_counter()
    model = train_mann(arrays["X_train"][::stride], arrays["Y_train"][::stride], arrays.get("X_test"),
                       arrays.get("Y_test"), epochs=args.epochs, out_dir=args.out, resume=args.resume,
                       seed=args.seed, batch_size=args.batch_size, lr=args.lr, n_experts=args.experts,
                       progress=False if args.quiet else None, input_noise=args.input_noise,
                       noise_columns=noise_columns(args.noise_on, arrays["X_train"].shape[1]),
                       **(joint_std_groups(arrays["X_train"].shape[1]) if args.shared_joint_std else {}),
                       **({"residual": joint_residual(arrays["X_train"].shape[1])} if args.residual_joints else {}),
                       metadata={"data": str(args.data), "stride": stride,
                                 "initial_joints": standing_posture(arrays["X_train"]).tolist(),
                                 "command": "adherent-lite train-mann " + " ".join(argv if argv is not None
                                                                                   else sys.argv[2:])})
    out = Path(args.out)
    model.save(out / "mann.pt", metadata=model.metadata)
    (out / "history.json").write_text(json.dumps(asdict(model.history), indent=1))
    print(f"trained {model.history.epochs} epochs in {time.perf_counter() - start:.0f} s this session "
          f"({model.history.wall_time:.0f} s in all); final train {model.history.train_loss[-1]:.4f}, "
          f"test {model.history.val_loss[-1]:.4f} (z-scored MSE); wrote {out / 'mann.pt'}")
    return 0
