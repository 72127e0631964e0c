"""Benchmark of MANN inference (thesis §5.5.1: ~3 ms per prediction on a 9th-gen i7), on one core.

* **Generator step**: one ``TrajectoryGenerator.step`` — joystick processing and blending (Eq. 5.4.3),
  the input features, the network (gating + blended experts) and the feasible-base update with its
  forward kinematics. Goal ≤ 0.5 ms.
* **Network alone**, for one sample, three ways in the same run:
  (a) ours: every expert's layer output from one matrix product, blended with θ (``BlendedLinear``);
  (b) peer: the direct reading of Eq. (5.1.7), W = Σₖ θₖ Wₖ and b = Σₖ θₖ bₖ formed for the sample,
      then y = W h + b (what a per-expert loop does);
  (c) peer: ``torch.jit.trace`` of (a).
  Each includes the gating network.
  The generator step is also timed with (b) in place of (a).

Run: ``python benchmarks/bench_mann.py [--steps 300]`` (uses the shipped weights when present,
else a freshly initialized MANN of the same size: the timing does not depend on the weights).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from torch.nn import functional as F

from adherent_lite.mann.generator import TrajectoryGenerator
from adherent_lite.mann.model import MANN, load_pretrained_mann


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


def median_ms(fn, n: int) -> float:
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def step_ms(model: MANN, steps: int, motion=None) -> float:
    gen = TrajectoryGenerator(model)
    if motion is not None:
        model.motion = motion
    try:
        for _ in range(20):
            gen.step((1.0, 0.0), (1.0, 0.0))
        script = [((np.cos(k / 50), np.sin(k / 50)), (1.0, 0.0)) for k in range(steps)]
        it = iter(script)
        return median_ms(lambda: gen.step(*next(it)), steps)
    finally:
        if motion is not None:
            del model.motion


def main(argv=None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    try:
        model, source = load_pretrained_mann(), "shipped weights"
    except FileNotFoundError:
        torch.manual_seed(0)
        model, source = MANN().eval(), "random weights"
    print(f"MANN K={model.n_experts}, {sum(p.numel() for p in model.parameters()):,} parameters ({source}), 1 thread")
    x = torch.randn(1, model.input_size)
    with torch.inference_mode():
        naive = naive_motion(model)
        assert torch.allclose(model(x), naive(x, model.gate(x)), atol=1e-5)
        traced = torch.jit.trace(model, x)
        res = {"net_ours": median_ms(lambda: model(x), 2000),
               "net_naive": median_ms(lambda: naive(x, model.gate(x)), 2000),
               "net_jit": median_ms(lambda: traced(x), 2000)}
    res["step_ours"] = step_ms(model, args.steps)
    res["step_naive"] = step_ms(model, args.steps, naive)
    print(f"network, one sample: ours {res['net_ours']:.3f} ms | naive blend-weights {res['net_naive']:.3f} ms "
          f"(x{res['net_naive'] / res['net_ours']:.2f}) | torch.jit {res['net_jit']:.3f} ms "
          f"(x{res['net_jit'] / res['net_ours']:.2f})")
    print(f"generator step (joystick + features + network + feasible base): ours {res['step_ours']:.3f} ms | "
          f"with the naive network {res['step_naive']:.3f} ms (x{res['step_naive'] / res['step_ours']:.2f}); "
          f"goal 0.5 ms, thesis ~3 ms per prediction")
    return res


if __name__ == "__main__":
    main()
