"""Multi-step (rollout) fine-tuning of the MANN: the network fed its own outputs (ours).

Taught in ``book/08_mann.ipynb``.

One-step training (thesis §5.5, :mod:`adherent_lite.mann.train`) shows the network only recorded
inputs. The generator feeds it its own: its joint state {s_i, ṡ_i} becomes the next input's
{s_{i−1}, ṡ_{i−1}}, and the past half of the window (P, D, V up to the current point) is the path
of the base it generated. A network that never saw its own slightly-off inputs has no reason to
pull them back, and in the loop a model trained one step at a time did not stop when the stick was
released (:mod:`adherent_lite.mann.stopping` has the measurements). Here a training sample is a
sequence of T consecutive frames of one clip, its outputs compared with the recorded y of each
frame (z-scored MSE, mean over the T steps, back-propagated through the chain: truncated BPTT),
in one of two ways:

* **Open loop** (:func:`rollout_loss`, rows :func:`sequence_starts`): the first input is the
  recorded x_k; in each later input only the joint state is replaced by the network's previous
  prediction; the past and future path stay recorded. ``steps=1`` is the one-step loss (tested).
* **Closed loop** (:class:`~adherent_lite.mann.closed_loop.ClosedLoop`, its own module): the
  generator builds each input, with its own past path, as in use.

Measured (:mod:`adherent_lite.mann.stopping`, "Why the one-step model did not stop"): the open loop
made the generator worse (chattering steps); the closed loop made it stop.

:func:`finetune_rollout` starts from a trained model (its z-score statistics are kept), with the
thesis' AdamW (weight decay 2.5e-3) at a constant learning rate, minibatches of sequences drawn by
a seeded generator; it checkpoints atomically and resumes. ``adherent-lite finetune-mann
[--closed-loop]`` runs it on the chapter-8 (or, with ``--crouching``, chapter-10) dataset.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from adherent_lite.atomic_files import atomic_torch_save
from adherent_lite.checks import as_count, as_finite_array, as_real, as_rng, int_seed
from adherent_lite.mann.closed_loop import ClosedLoop
from adherent_lite.mann.model import MANN

CHECKPOINT = "rollout_checkpoint.pt"


def sequence_starts(clip, frame, test, steps: int, split: str = "train") -> np.ndarray:
    """Rows k of a stacked dataset (:class:`~adherent_lite.mann.dataset.MannDataset` ``clip``,
    ``frame``, ``test``, rows of a clip in frame order) where rows k … k+steps−1 are consecutive
    frames of one clip, all in ``split``."""
    clip, frame, test = (np.asarray(a) for a in (clip, frame, test))
    if not clip.shape == frame.shape == test.shape or clip.ndim != 1:
        raise ValueError(f"clip, frame and test must be 1-D arrays of one length; got {clip.shape}, "
                         f"{frame.shape}, {test.shape}")
    steps = as_count(steps, "steps")
    if split not in ("train", "test"):
        raise ValueError(f"split must be 'train' or 'test'; got {split!r}")
    n = len(clip) - steps + 1
    if n <= 0:
        return np.zeros(0, int)
    k = np.arange(n)
    last = k + steps - 1
    ok = (clip[last] == clip[k]) & (frame[last] - frame[k] == steps - 1)
    wanted = test == (split == "test")
    # every row of the sequence in the split: count split rows with a cumulative sum
    inside = np.concatenate([[0], np.cumsum(wanted)])
    ok &= inside[last + 1] - inside[k] == steps
    return k[ok]


def joint_feedback(model: MANN) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """(x columns, y columns, scale, offset): the z-scored input joint state {s_{i−1}, ṡ_{i−1}} that
    the z-scored output {s_i, ṡ_i} becomes, x_z[cols_x] = y_z[cols_y] · scale + offset (the
    physical value de-normalized with the output statistics, normalized with the input's)."""
    from adherent_lite.mann.features import HEAD_LAYOUT, LAYOUT

    layout = {LAYOUT.input_size: LAYOUT, HEAD_LAYOUT.input_size: HEAD_LAYOUT}.get(model.input_size)
    if layout is None or model.output_size != layout.output_size:
        raise ValueError(f"rollout training needs a MANN of Eqs. 5.4.1/5.4.2 (137 -> 101) or 6.3.1/6.3.2 "
                         f"(161 -> 113); got {model.input_size} -> {model.output_size}")
    if "residual" in model.config:
        raise ValueError("rollout training is for a MANN that predicts s_i itself (no residual outputs)")
    arange = lambda block, n: torch.arange(n)[block]
    xc = torch.cat([arange(layout.x[b], layout.input_size) for b in ("s_prev", "s_dot_prev")])
    yc = torch.cat([arange(layout.y[b], layout.output_size) for b in ("s", "s_dot")])
    scale = model.y_std[yc] / model.x_std[xc]
    offset = (model.y_mean[yc] - model.x_mean[xc]) / model.x_std[xc]
    return xc, yc, scale, offset


def rollout_loss(model: MANN, x: torch.Tensor, y: torch.Tensor, feedback=None) -> torch.Tensor:
    """Mean z-scored MSE over a batch of sequences x (B, T, n), y (B, T, m), each input after the
    first with its joint state replaced by the previous prediction (module docstring)."""
    if x.ndim != 3 or y.ndim != 3 or x.shape[:2] != y.shape[:2]:
        raise ValueError(f"x and y must be (B, T, n) and (B, T, m) sequences; got {tuple(x.shape)}, {tuple(y.shape)}")
    xc, yc, scale, offset = feedback or joint_feedback(model)
    total = 0.0
    pred = None
    for t in range(x.shape[1]):
        xt = x[:, t]
        if pred is not None:
            xt = xt.clone()
            xt[:, xc] = pred[:, yc] * scale + offset
        pred = model(xt)
        total = total + torch.mean((pred - y[:, t]) ** 2)
    return total / x.shape[1]


@dataclass
class RolloutHistory:
    """Per chunk of ``log_every`` updates: ``updates`` done, ``train_loss`` (mean rollout loss of the
    chunk, dropout on) and ``val_loss`` (eval mode, on the validation sequences); ``wall_time`` [s]
    summed over sessions."""

    updates: list = field(default_factory=list)
    train_loss: list = field(default_factory=list)
    val_loss: list = field(default_factory=list)
    wall_time: float = 0.0


def finetune_rollout(model: MANN, X, Y, starts, steps: int = 30, updates: int = 2000, *, batch_size: int = 64,
                     lr: float = 1e-4, weight_decay: float = 2.5e-3, val_starts=None, seed: int = 0, out_dir=None,
                     resume: bool = False, log_every: int = 100, progress: bool | None = None,
                     closed_loop: ClosedLoop | None = None) -> MANN:
    """Fine-tune a trained ``model`` (in place; returned in eval mode with ``.rollout_history``) on
    sequences of ``steps`` frames starting at rows ``starts`` of the physical features X, Y (e.g. a
    dataset's, rows from :func:`sequence_starts`): ``updates`` AdamW steps on minibatches of
    ``batch_size`` sequences, each drawn at random with the seeded generator. ``val_starts``: rows
    of validation sequences (at most 512 used) for the logged validation loss. ``out_dir``: folder
    of ``rollout_checkpoint.pt`` (every ``log_every`` updates); ``resume`` continues from it.
    ``closed_loop``: a :class:`ClosedLoop` on the dataset of X, Y (then ``starts`` from its
    :meth:`~ClosedLoop.starts`, sequences of ``steps`` + 1 rows): the generator in the loop
    instead of the recorded path."""
    from tqdm.auto import tqdm

    from adherent_lite.mann.train import seeded_torch

    if not isinstance(model, MANN):
        raise TypeError(f"model must be a MANN; got {type(model).__name__}")
    X = as_finite_array(X, "X", ndim=(2,))
    Y = as_finite_array(Y, "Y", ndim=(2,))
    if X.shape != (len(X), model.input_size) or Y.shape != (len(X), model.output_size):
        raise ValueError(f"X and Y must be (N, {model.input_size}) and (N, {model.output_size}); got {X.shape}, {Y.shape}")
    steps, updates, batch_size, log_every = (as_count(v, name) for v, name in (
        (steps, "steps"), (updates, "updates"), (batch_size, "batch_size"), (log_every, "log_every")))
    if closed_loop is not None and not isinstance(closed_loop, ClosedLoop):
        raise TypeError(f"closed_loop must be a ClosedLoop; got {type(closed_loop).__name__}")
    if closed_loop is not None and batch_size > len(closed_loop.generators):
        raise ValueError(f"batch_size ({batch_size}) is more than the closed loop's {len(closed_loop.generators)} generators")
    span = steps + (closed_loop is not None)  # rows per sequence: a closed loop starts one row before
    starts = np.asarray(starts, dtype=int)
    for name, rows in (("starts", starts), ("val_starts", None if val_starts is None else np.asarray(val_starts, int))):
        if rows is not None and (rows.ndim != 1 or (rows.size and (rows.min() < 0 or rows.max() + span > len(X)))):
            raise ValueError(f"{name} must be rows k with k + steps <= {len(X)}")
    if starts.size == 0:
        raise ValueError("starts is empty: no sequence of that many consecutive frames")
    feedback = joint_feedback(model)
    seed = int_seed(seed)
    rng = as_rng(seed)
    ckpt_path = None if out_dir is None else Path(out_dir) / CHECKPOINT
    x = model.normalize_x(X)
    y = (torch.from_numpy(Y.astype(np.float32)) - model.y_mean) / model.y_std
    offsets = np.arange(span)
    val = None
    if val_starts is not None and len(val_starts):
        picked = np.asarray(val_starts, int)[np.linspace(0, len(val_starts) - 1, min(512, len(val_starts))).astype(int)]
        val = picked[:, None] + offsets

    def loss_of(rows: np.ndarray) -> torch.Tensor:
        if closed_loop is not None:
            return closed_loop.loss(model, rows, y, feedback)
        index = torch.from_numpy(rows)
        return rollout_loss(model, x[index], y[index], feedback)
    with seeded_torch(seed):
        optimizer = torch.optim.AdamW(model.parameters(), lr=as_real(lr, "lr", low=0, low_open=True),
                                      weight_decay=as_real(weight_decay, "weight_decay", low=0))
        history, done = RolloutHistory(), 0
        if resume:
            if ckpt_path is None or not ckpt_path.exists():
                raise FileNotFoundError(f"resume=True needs a checkpoint; {ckpt_path} does not exist")
            ckpt = torch.load(ckpt_path, map_location="cpu", weights_only=False)
            if ckpt["config"] != model.config or ckpt["steps"] != steps or ckpt.get("closed_loop") != (closed_loop is not None):
                raise ValueError(f"{ckpt_path} was written for another architecture or sequence length")
            model.load_state_dict(ckpt["model"])
            optimizer.load_state_dict(ckpt["optimizer"])
            history, done = RolloutHistory(**ckpt["history"]), ckpt["done"]
            rng.bit_generator.state = ckpt["numpy_rng"]
            torch.set_rng_state(ckpt["torch_rng"])
        settings = {"steps": steps, "closed_loop": closed_loop is not None, "updates": updates, "batch_size": batch_size,
                    "joystick": closed_loop.joystick if closed_loop is not None else 0.0,
                    "foot_weight": closed_loop.foot_weight if closed_loop is not None else 0.0,
                    "drift_weight": closed_loop.drift_weight if closed_loop is not None else 0.0,
                    "lr": lr, "weight_decay": weight_decay, "seed": seed}
        bar = tqdm(total=updates, initial=done, desc=f"rollout T={steps}", unit="update",
                   disable=None if progress is None else not progress)
        chunk, start = [], time.perf_counter()
        while done < updates:
            model.train()
            rows = starts[rng.integers(0, len(starts), batch_size)][:, None] + offsets
            optimizer.zero_grad(set_to_none=True)
            loss = loss_of(rows)
            loss.backward()
            optimizer.step()
            chunk.append(float(loss.detach()))
            done += 1
            bar.update()
            if done % log_every == 0 or done == updates:
                model.eval()
                with torch.no_grad():
                    history.val_loss.append(float(np.mean([float(loss_of(val[i:i + batch_size])) for i in
                                                           range(0, len(val), batch_size)])) if val is not None
                                            else float("nan"))
                history.updates.append(done)
                history.train_loss.append(float(np.mean(chunk)))
                history.wall_time += time.perf_counter() - start
                chunk, start = [], time.perf_counter()
                bar.set_postfix(train=f"{history.train_loss[-1]:.4f}", val=f"{history.val_loss[-1]:.4f}")
                if ckpt_path is not None:
                    ckpt_path.parent.mkdir(parents=True, exist_ok=True)
                    atomic_torch_save({"config": model.config, "steps": steps, "closed_loop": closed_loop is not None,
                                  "settings": settings, "model": model.state_dict(),
                                  "optimizer": optimizer.state_dict(), "history": asdict(history), "done": done,
                                  "numpy_rng": rng.bit_generator.state, "torch_rng": torch.get_rng_state()},
                                 ckpt_path)
        bar.close()
    model.rollout_history = history
    _add_stage(model, settings, history)
    return model.eval()


def _add_stage(model: MANN, settings: dict, history: RolloutHistory) -> None:
    """Append one fine-tuning stage to ``model.metadata["rollout_stages"]`` (provenance)."""
    metadata = getattr(model, "metadata", {})
    stage = {**settings, "updates_done": history.updates[-1] if history.updates else 0,
             "wall_time_s": round(history.wall_time, 1), "history": asdict(history)}
    model.metadata = {**metadata, "rollout_stages": [*metadata.get("rollout_stages", []), stage]}


def model_from_checkpoint(base, run_dir) -> MANN:
    """The model of a fine-tuning run's ``rollout_checkpoint.pt`` (e.g. a run stopped early, or its best
    update): the MANN file ``base`` it started from, with the checkpoint's weights and, appended to
    its metadata's ``rollout_stages``, the stage so far (settings, updates done, history)."""
    from adherent_lite.mann.model import load_mann

    model = load_mann(base)
    ckpt = torch.load(Path(run_dir) / CHECKPOINT, map_location="cpu", weights_only=False)
    if ckpt["config"] != model.config:
        raise ValueError(f"{run_dir} fine-tuned another architecture than {base}")
    model.load_state_dict(ckpt["model"])
    settings = ckpt.get("settings", {"steps": ckpt["steps"], "closed_loop": ckpt.get("closed_loop", False)})
    _add_stage(model, settings, RolloutHistory(**ckpt["history"]))
    return model.eval()


def finetune_mann_main(argv=None) -> int:
    """``adherent-lite finetune-mann``: rollout fine-tuning (module docstring) of a saved MANN on the
    chapter-8 (or, with --crouching, chapter-10) dataset, checkpointing in --out."""
    import argparse
    import json
    import sys

    from adherent_lite.mann.dataset import build_dataset
    from adherent_lite.mann.model import load_mann

    parser = argparse.ArgumentParser(prog="adherent-lite finetune-mann", description=finetune_mann_main.__doc__)
    parser.add_argument("--model", required=True, help="the trained MANN to start from (a mann.pt)")
    parser.add_argument("--out", required=True, help="run folder: rollout_checkpoint.pt, mann.pt, rollout_history.json")
    parser.add_argument("--crouching", action="store_true", help="the crouching dataset (161 -> 113 features)")
    parser.add_argument("--data-seed", type=int, default=0)
    parser.add_argument("--scale", type=float, default=1.0)
    parser.add_argument("--steps", type=int, default=30, help="frames per sequence T (default 30: 0.5 s)")
    parser.add_argument("--updates", type=int, default=2000)
    parser.add_argument("--batch-size", type=int, default=64, help="sequences per update")
    parser.add_argument("--lr", type=float, default=1e-4)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--closed-loop", action="store_true", help="the generator in the loop (its own past path "
                        "and blended future) instead of the recorded path (module docstring)")
    parser.add_argument("--transition-weight", type=int, default=0, metavar="W",
                        help="with --closed-loop: draw the sequences that start at a start or stop (ClosedLoop."
                        "transitions) W + 1 times as often (default 0: uniformly)")
    parser.add_argument("--side-weight", type=int, default=0, metavar="W",
                        help="with --closed-loop: draw the sequences that start side-stepping (ClosedLoop.sideways) "
                        "W + 1 times as often (default 0)")
    parser.add_argument("--joystick", type=float, default=0.0, metavar="FRACTION",
                        help="with --closed-loop: the fraction of each batch driven by the joystick reading that asks "
                        "for the clip's future instead of the future itself (ClosedLoop.stick; default 0)")
    parser.add_argument("--foot-weight", type=float, default=0.0, metavar="W",
                        help="with --closed-loop: add W times the foot-placement error [cm^2] (ClosedLoop.foot_error)")
    parser.add_argument("--drift-weight", type=float, default=0.0, metavar="W",
                        help="with --closed-loop: add W times the squared error of the base displacement the support "
                        "sole implies, summed over the rollout [cm^2] (ClosedLoop.support_motion_error)")
    parser.add_argument("--resume", action="store_true", help="continue from OUT/rollout_checkpoint.pt")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    model = load_mann(args.model)
    ds = build_dataset(seed=args.data_seed, scale=args.scale, crouching=args.crouching, progress=not args.quiet)
    loop = (ClosedLoop(model, ds, args.batch_size, joystick=args.joystick, foot_weight=args.foot_weight,
                       drift_weight=args.drift_weight)
            if args.closed_loop else None)
    starts = {split: loop.starts(args.steps, split) if loop else sequence_starts(ds.clip, ds.frame, ds.test,
                                                                                  args.steps, split)
              for split in ("train", "test")}
    if loop:  # repeated rows, selected on the uniform set of starts
        uniform = starts["train"]
        starts["train"] = np.concatenate([uniform, *[loop.transitions(uniform)] * args.transition_weight,
                                          *[loop.sideways(uniform)] * args.side_weight])
    finetune_rollout(model, ds.X, ds.Y, starts["train"], args.steps, args.updates, batch_size=args.batch_size,
                     lr=args.lr, val_starts=starts["test"], seed=args.seed, out_dir=args.out, resume=args.resume,
                     progress=False if args.quiet else None, closed_loop=loop)
    out = Path(args.out)
    command = "adherent-lite finetune-mann " + " ".join(argv if argv is not None else sys.argv[2:])
    model.save(out / "mann.pt", metadata={**model.metadata, "finetune_command": command})
    (out / "rollout_history.json").write_text(json.dumps(asdict(model.rollout_history), indent=1))
    h = model.rollout_history
    print(f"{h.updates[-1]} updates in {h.wall_time:.0f} s; rollout loss train {h.train_loss[-1]:.4f}, "
          f"test {h.val_loss[-1]:.4f} (z-scored MSE over T = {args.steps}); wrote {out / 'mann.pt'}")
    return 0
