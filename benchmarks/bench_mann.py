"""Benchmark of MANN inference (thesis §5.5.1: ~3 ms per prediction on a 9th-gen i7), on one core.

* **Generator step**: one ``TrajectoryGenerator.step`` — joystick processing and blending (Eq. 5.4.3),
  the input features, the network (gating + blended experts) and the feasible-base update with its
  forward kinematics. Goal ≤ 0.5 ms. Timed for the upright model (137 → 101) and the crouching one
  (161 → 113, head block), with the stick moving at every frame and held, three ways in the same run,
  the generators taking turns of 25 steps (so that a change of machine load hits all of them alike):
  (a) ours: the network through :class:`~adherent_lite.mann.model.SamplePredictor` (float32 numpy);
  (b) peer: the network through the model's modules (``model.gate``, ``model.motion`` under
      ``torch.inference_mode``), as the step ran it before — the same numbers to float32 rounding
      (the two rollouts are checked to stay within 1 mm of each other);
  (c) peer: (b) with the naive expert blend below.
* **Network alone**, for one sample, three ways in the same run:
  (a) ours: every expert's layer output from one matrix product, blended with θ (``BlendedLinear``);
  (b) peer: the direct reading of Eq. (5.1.7), W = Σₖ θₖ Wₖ and b = Σₖ θₖ bₖ formed for the sample,
      then y = W h + b (what a per-expert loop does);
  (c) peer: ``torch.jit.trace`` of (a).
  Each includes the gating network; also (a) through ``SamplePredictor`` (with the z-scoring).

**What a step saves, and the measured figures.** The step gives the
same numbers, bit for bit, as the loop written plainly (kept in ``tests/test_mann_generator.py``),
with less work around the network: the joystick is processed only when its reading changes (a
held stick costs a tuple comparison);
the generated past lives in one (52, 6) array whose rows move up in place, and its P, D, V blocks
are rotated into L with one product; Ψ blends all blocks at once; one forward-kinematics pass per
frame gives the sole vertices, the chest (facing direction) and the head; the network runs through
:class:`~adherent_lite.mann.model.SamplePredictor` (float32 numpy ``sgemv``: the three expert
products of the upright network take ~0.07 ms, against ~0.2 ms through torch's kernels for one
row). Measured on a 2-core machine, the generators taking turns of 25 steps, two runs (2026-12-24):
upright model, stick held 0.17 ms against 0.24 ms with the network through its modules, stick moving
0.22 against 0.31 ms (the moving stick adds the desired path's 513-point arc length and its blending);
crouching model (K = 8, 12.9 MB of weights) 0.26 and 0.31 ms held and moving; the network alone 0.10 ms
through ``SamplePredictor`` (z-scoring included), 0.14 ms as ``BlendedLinear`` modules, 0.11 ms as
``torch.jit``. A third run with two niced trainings on the cores gave the same figures. Hosts differ:
the machines of two earlier sessions measured the upright step at 0.38–0.49 ms held and 0.50–0.65 ms
moving with the same step.
Thesis §5.5.1 reports ~3 ms per prediction on a 9th-gen i7.

Run: ``python benchmarks/bench_mann.py [--steps 400]`` (uses the shipped weights when present,
else a freshly initialized MANN of the same size: the timing does not depend on the weights).
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
import torch
from torch.nn import functional as F

from adherent_lite.mann.generator import TrajectoryGenerator
from adherent_lite.mann.model import MANN, SamplePredictor, load_pretrained_mann


def naive_motion(model: MANN):
    """Eq. (5.1.7) as written: blend each layer's weights for the sample, then apply them."""
    def motion(x, theta):
        h = x
        for i, layer in enumerate(model.layers):
            W = torch.einsum("k,koi->oi", theta[0], layer.weight)
            b = theta[0] @ layer.bias
            h = F.linear(h, W, b)
            if i < len(model.layers) - 1:
                h = F.elu(h)
        return h
    return motion


def module_predictor(model: MANN, motion=None):
    """The network as the generator step called it before ``SamplePredictor``: through the modules."""
    motion = motion or model.motion

    def predict(x):
        with torch.inference_mode():
            xn = (torch.from_numpy(x.astype(np.float32)).unsqueeze(0) - model.x_mean) / model.x_std
            theta = model.gate(xn)
            y_z = motion(xn, theta)[0]
            y = model.add_residual((y_z * model.y_std + model.y_mean).numpy().astype(np.float64), x)
        return y, theta[0].numpy().astype(np.float64), y_z.numpy()
    return predict


def median_ms(fn, n: int) -> float:
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def step_ms(model: MANN, steps: int, held: bool) -> dict[str, float]:
    """Median step time [ms] of the generator with each network path, stepping in turn."""
    gens = {"ours": TrajectoryGenerator(model), "modules": TrajectoryGenerator(model),
            "naive": TrajectoryGenerator(model)}
    gens["modules"]._predict = module_predictor(model)
    gens["naive"]._predict = module_predictor(model, naive_motion(model))
    for gen in gens.values():
        for _ in range(20):
            gen.step((1.0, 0.0), (1.0, 0.0))
    times = {name: [] for name in gens}
    block = 25  # each generator runs 25 steps in turn: the same machine load, without one's network
    for start in range(0, steps, block):  # evicting the other's working set at every step
        for name, gen in gens.items():
            for k in range(start, min(start + block, steps)):
                motion = (1.0, 0.0) if held else (float(np.cos(k / 50)), float(np.sin(k / 50)))
                t0 = time.perf_counter()
                gen.step(motion, (1.0, 0.0))
                times[name].append(time.perf_counter() - t0)
    gap = np.abs(gens["ours"].trajectory().base_poses - gens["modules"].trajectory().base_poses).max()
    assert gap < 1e-3, f"SamplePredictor and the modules must generate the same trajectory (gap {gap:.1e})"
    return {name: 1e3 * float(np.median(t)) for name, t in times.items()}


def load(crouching: bool) -> tuple[MANN, str]:
    try:
        return load_pretrained_mann(crouching=crouching), "shipped weights"
    except FileNotFoundError:
        torch.manual_seed(0)
        sizes = dict(input_size=161, output_size=113) if crouching else {}
        return MANN(**sizes).eval(), "random weights"


def main(argv=None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=400)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    model, source = load(crouching=False)
    print(f"MANN K={model.n_experts}, {sum(p.numel() for p in model.parameters()):,} parameters ({source}), 1 thread")
    x = torch.randn(1, model.input_size)
    x_phys = model.x_mean.numpy().astype(float) + np.random.default_rng(0).normal(size=model.input_size)
    with torch.inference_mode():
        naive = naive_motion(model)
        assert torch.allclose(model(x), naive(x, model.gate(x)), atol=1e-5)
        with warnings.catch_warnings():  # the size check in forward is traced as a constant: fine here
            warnings.simplefilter("ignore")
            traced = torch.jit.trace(model, x, check_trace=False)
        predictor = SamplePredictor(model)
        res = {"net_ours": median_ms(lambda: model(x), 2000),
               "net_naive": median_ms(lambda: naive(x, model.gate(x)), 2000),
               "net_jit": median_ms(lambda: traced(x), 2000),
               "net_predictor": median_ms(lambda: predictor(x_phys), 2000)}
    print(f"network, one sample: ours {res['net_ours']:.3f} ms | naive blend-weights {res['net_naive']:.3f} ms "
          f"(x{res['net_naive'] / res['net_ours']:.2f}) | torch.jit {res['net_jit']:.3f} ms "
          f"(x{res['net_jit'] / res['net_ours']:.2f}) | SamplePredictor (z-scoring included) "
          f"{res['net_predictor']:.3f} ms")
    for crouching in (False, True):
        if crouching:
            model, source = load(crouching=True)
        label = f"{model.input_size}->{model.output_size}"
        for held in (False, True):
            t = step_ms(model, args.steps, held)
            key = f"step_{'crouching' if crouching else 'upright'}_{'held' if held else 'moving'}"
            res.update({f"{key}_{name}": v for name, v in t.items()})
            stick = "held" if held else "moving"
            print(f"generator step, {label} ({source}), stick {stick}: ours {t['ours']:.3f} ms | "
                  f"network through its modules {t['modules']:.3f} ms (x{t['modules'] / t['ours']:.2f}) | "
                  f"naive network {t['naive']:.3f} ms (x{t['naive'] / t['ours']:.2f})")
    print("goal 0.5 ms per step; thesis ~3 ms per prediction")
    return res


if __name__ == "__main__":
    main()
