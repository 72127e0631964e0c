"""Turning a MANN training run into a shipped model: the upright one of chapter 8 (thesis §5.4–5.5)
and the crouching one of chapter 10 (thesis §6.3.2).

Taught in ``book/08_mann.ipynb`` and ``book/10_crouching.ipynb``.

``python -m adherent_lite.mann.release --upright RUN OUT`` reads ``RUN/mann.pt`` (written by
``adherent-lite train-mann``) and saves it to ``OUT`` with, in its metadata:

* ``joystick_axes``: :data:`JOYSTICK_AXES`, which the generator then uses by default;
* ``minutes_table``: the Table 5.1 analogue of the training data;
* ``stop_report``: :func:`~adherent_lite.mann.stopping.stop_test` numbers (standing from rest,
  stopping after forward, backward and left walking);
* ``recorded_stops``: :func:`~adherent_lite.mann.stopping.recorded_stops` through the stops of
  :func:`stop_clip`, a synthetic forward walk the network never saw.

``--base BASE`` (a run fine-tuned by ``adherent-lite finetune-mann``): also ``one_step``, the same
two reports for BASE, the model the fine-tuning started from, so the chapter can compare them.

``python -m adherent_lite.mann.release RUN OUT [OTHER_RUN ...]`` does the same for a crouching run
(``adherent-lite train-mann --crouching``), with in its metadata:

* ``head_targets``: the crouch button's targets, the averages of the crouching dataset's train split
  (:meth:`~adherent_lite.mann.crouch.HeadTargets.from_dataset`);
* ``joystick_axes``: :data:`JOYSTICK_AXES`, so both generators take the same joystick;
* ``minutes_table``: the Table 5.1/6.1 analogue of the training data;
* ``k_comparison``: :func:`~adherent_lite.mann.evaluation.crouch_report` numbers of RUN and of every
  OTHER_RUN (e.g. K = 4 against K = 8), keyed by their number of experts: the generations, the
  Table 6.4 means, the one-step test RMSE upright and crouched
  (:func:`~adherent_lite.mann.evaluation.crouch_rmse`) and the Fig. 6.15 blending coefficients at
  10 Hz (``blending_t``, ``blending``).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

BLENDING_EVERY = 6
"""Every how many 60 Hz frames the k_comparison keeps the blending coefficients (10 Hz)."""
JOYSTICK_AXES = (0.40, 0.25, 0.20)
"""(forward, backward, side) semi-axes [m] of the desired path (§5.4.2) stored with the shipped
models: the thesis' forward and backward ones, and a side one matched to the synthetic data's
side-stepping (the held-out side clip's path of the next second spans ~0.2 m sideways while
stepping, ``book/08_mann.ipynb`` §8.6; thesis 0.35 m)."""
STOP_TESTS = {"rest": (0.0, 0.0), "forward": (1.0, 0.0), "backward": (-1.0, 0.0), "left": (0.0, 1.0)}
"""Walking directions of the stored :func:`~adherent_lite.mann.stopping.stop_test` numbers ("rest":
standing from rest, no walking)."""


def stop_report(model) -> dict:
    """:func:`~adherent_lite.mann.stopping.stop_test` of each of :data:`STOP_TESTS` (4 s of walking,
    6 s after the release), the numbers only."""
    from adherent_lite.mann.stopping import stop_test

    out = {}
    for name, walk in STOP_TESTS.items():
        r = stop_test(model, walk=walk, walk_seconds=0.0 if name == "rest" else 4.0)
        out[name] = {k: v for k, v in r.items() if k != "generator"}
    return out


def stop_clip(robot=None):
    """The held-out clip of the stored ``recorded_stops``: 30 s of synthetic forward walking (seed 3,
    not a training clip) with stops of 4.4 and 6.5 s, retargeted."""
    from adherent_lite.mocap.synth import generate_clip
    from adherent_lite.retarget import retarget

    return retarget(generate_clip("forward", duration=30.0, seed=3).motion, robot, progress=False)


def _stop_reports(model, clip) -> dict:
    from adherent_lite.mann.stopping import recorded_stops

    return {"stop_report": stop_report(model), "recorded_stops": recorded_stops(model, clip)}


def release_upright(run, out, seed: int = 0, scale: float = 1.0, dataset=None, base=None) -> dict:
    """Save ``run``'s upright model to ``out`` with the metadata of the module docstring; returns the
    metadata. ``dataset``: the :class:`~adherent_lite.mann.dataset.MannDataset` the run trained on
    (default ``build_dataset(seed, scale)``, from the cache or built); ``base``: the MANN file a
    fine-tuned run started from (its reports are stored as ``one_step``)."""
    import torch

    from adherent_lite.mann.dataset import build_dataset
    from adherent_lite.mann.model import load_mann
    from adherent_lite.robots import icub

    torch.set_num_threads(1)  # one sample per generator step: threads only add overhead
    model = load_mann(Path(run) / "mann.pt")
    if model.input_size != 137:
        raise ValueError(f"{run} holds a MANN with {model.input_size} inputs; an upright one has 137")
    if dataset is None:
        dataset = build_dataset(seed=seed, scale=scale, progress=False)
    clip = stop_clip(icub())
    model.metadata = {**model.metadata, "joystick_axes": list(JOYSTICK_AXES)}
    reports = _stop_reports(model, clip)
    if base is not None:
        one_step = load_mann(base)
        one_step.metadata = {**one_step.metadata, "joystick_axes": list(JOYSTICK_AXES)}
        reports["one_step"] = _stop_reports(one_step, clip)
    metadata = json.loads(json.dumps({**model.metadata, "minutes_table": dataset.minutes_table(), **reports},
                                     default=float))
    model.save(out, metadata=metadata)
    return metadata


def release_crouching(run, out, others=(), seed: int = 0, scale: float = 1.0, dataset=None) -> dict:
    """Save ``run``'s model to ``out`` with the metadata of the module docstring; returns the metadata.
    ``dataset``: the crouching :class:`~adherent_lite.mann.dataset.MannDataset` the runs trained on
    (default ``build_dataset(seed, scale, crouching=True)``, from the cache or built)."""
    import torch

    from adherent_lite.mann.crouch import HeadTargets
    from adherent_lite.mann.dataset import build_dataset
    from adherent_lite.mann.evaluation import crouch_report, crouch_rmse
    from adherent_lite.mann.model import load_mann

    torch.set_num_threads(1)  # one sample per generator step: threads only add overhead
    if dataset is None:
        dataset = build_dataset(seed=seed, scale=scale, crouching=True, progress=False)
    shared = {"head_targets": HeadTargets.from_dataset(dataset).to_dict(),
              "joystick_axes": list(JOYSTICK_AXES)}
    comparison = {}
    for path in [run, *others]:
        model = load_mann(Path(path) / "mann.pt")
        if model.input_size != 161:
            raise ValueError(f"{path} holds a MANN with {model.input_size} inputs; a crouching one has 161")
        model.metadata = {**model.metadata, **shared}
        report = crouch_report(model)
        history = model.metadata["history"]
        comparison[str(model.n_experts)] = {
            "directions": report["directions"], "table_6_4": report["table_6_4"],
            "test_rmse": crouch_rmse(model, dataset),
            "blending_t": np.asarray(report["t"])[::BLENDING_EVERY].tolist(),
            "blending": np.asarray(report["blending"])[::BLENDING_EVERY].tolist(),
            "epochs": model.metadata["epochs"], "wall_time_s": model.metadata["wall_time_s"],
            "final_train_loss": history["train_loss"][-1], "final_val_loss": history["val_loss"][-1]}
    model = load_mann(Path(run) / "mann.pt")
    metadata = json.loads(json.dumps({**model.metadata, **shared, "minutes_table": dataset.minutes_table(),
                                      "k_comparison": comparison}, default=float))
    model.save(out, metadata=metadata)
    return metadata


def main(argv=None) -> int:
    """``python -m adherent_lite.mann.release [--upright [--base BASE]] RUN OUT [OTHER_RUN ...]``"""
    args = list(sys.argv[1:] if argv is None else argv)
    upright = "--upright" in args
    args = [a for a in args if a != "--upright"]
    base = None
    if "--base" in args and args.index("--base") + 1 < len(args):
        k = args.index("--base")
        base, args = args[k + 1], args[:k] + args[k + 2:]
    if len(args) < 2 or (upright and len(args) != 2) or (base is not None and not upright):
        print(main.__doc__)
        return 2
    if upright:
        metadata = release_upright(args[0], args[1], base=base)
        for name, row in metadata["stop_report"].items():
            print(f"{name}: walked {row['walked_m']:.2f} m, then settled in {row['settle_s']:.2f} s, drifted "
                  f"{row['drift_m']:.2f} m, {row['steps_after']} steps")
        print(f"wrote {args[1]}")
        return 0
    metadata = release_crouching(args[0], args[1], args[2:])
    for k, row in metadata["k_comparison"].items():
        crouched = {d: round(v["travelled_m"], 2) for d, v in row["directions"].items() if d.endswith("_crouched")}
        print(f"K = {k}: {row['epochs']} epochs, val loss {row['final_val_loss']:.3f}, travelled crouched {crouched}")
    print(f"wrote {args[1]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
