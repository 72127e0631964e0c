"""Turning a crouching MANN training run into the shipped model of chapter 10 (thesis §6.3.2).

Taught in ``book/10_crouching.ipynb``.

``python -m adherent_lite.mann.release RUN OUT [OTHER_RUN ...]`` reads ``RUN/mann.pt`` (written by
``adherent-lite train-mann --crouching``) and saves it to ``OUT`` with what the generator and the
chapter need in its metadata:

* ``head_targets``: the crouch button's targets, the averages of the crouching dataset's train split
  (:meth:`~adherent_lite.mann.crouch.HeadTargets.from_dataset`);
* ``joystick_axes``: those of the shipped upright model (chapter 8), so both generators take the same
  joystick;
* ``minutes_table``: the Table 5.1/6.1 analogue of the training data;
* ``k_comparison``: :func:`~adherent_lite.mann.evaluation.crouch_report` numbers of RUN and of every
  OTHER_RUN (e.g. K = 4 against K = 8), keyed by their number of experts.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def release_crouching(run, out, others=(), seed: int = 0, scale: float = 1.0, dataset=None) -> dict:
    """Save ``run``'s model to ``out`` with the metadata of the module docstring; returns the metadata.
    ``dataset``: the crouching :class:`~adherent_lite.mann.dataset.MannDataset` the runs trained on
    (default ``build_dataset(seed, scale, crouching=True)``, from the cache or built)."""
    import torch

    from adherent_lite.mann.crouch import HeadTargets
    from adherent_lite.mann.dataset import build_dataset
    from adherent_lite.mann.evaluation import crouch_report
    from adherent_lite.mann.model import load_mann, load_pretrained_mann

    torch.set_num_threads(1)  # one sample per generator step: threads only add overhead
    if dataset is None:
        dataset = build_dataset(seed=seed, scale=scale, crouching=True, progress=False)
    shared = {"head_targets": HeadTargets.from_dataset(dataset).to_dict(),
              "joystick_axes": list(load_pretrained_mann().metadata["joystick_axes"])}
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
            "epochs": model.metadata["epochs"], "wall_time_s": model.metadata["wall_time_s"],
            "final_train_loss": history["train_loss"][-1], "final_val_loss": history["val_loss"][-1]}
    model = load_mann(Path(run) / "mann.pt")
    metadata = json.loads(json.dumps({**model.metadata, **shared, "minutes_table": dataset.minutes_table(),
                                      "k_comparison": comparison}, default=float))
    model.save(out, metadata=metadata)
    return metadata


def main(argv=None) -> int:
    """``python -m adherent_lite.mann.release RUN OUT [OTHER_RUN ...]``"""
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) < 2:
        print(__doc__.split("\n\n")[1])
        return 2
    metadata = release_crouching(args[0], args[1], args[2:])
    for k, row in metadata["k_comparison"].items():
        crouched = {d: round(v["travelled_m"], 2) for d, v in row["directions"].items() if d.endswith("_crouched")}
        print(f"K = {k}: {row['epochs']} epochs, val loss {row['final_val_loss']:.3f}, travelled crouched {crouched}")
    print(f"wrote {args[1]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
