"""Single-image inference time of the Appendix-A texture classifier: ours vs a frozen TorchScript twin.

Run:  python benchmarks/bench_texture.py [--repeat 2000] [--threads 1]

The robot classifies one palm frame at a time (thesis §A: the network was scaled down by 32 "to
meet the real-time inference constraints"). This times one forward pass on a single 9×11 image:

* ours: ``TextureNet.forward`` in eager mode, including its input checks (shape, dtype, NaN);
* peer: the same weights traced with ``torch.jit.trace`` and frozen with ``torch.jit.freeze``
  (batch norm folded into the convolutions, no Python per layer, no input checks);
* for scale, the full-size network (``width_divisor=1``) in eager mode.

Both small networks are checked to give the same probabilities first; the ratio ours / peer > 1
means the TorchScript twin is faster.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
import torch

from adherent_lite import texture


def median_time(fn, x, repeat: int) -> float:
    for i in range(20):  # warm-up (and TorchScript profiling runs)
        fn(x[i % len(x) : i % len(x) + 1])
    times = []
    for i in range(repeat):
        xi = x[i % len(x) : i % len(x) + 1]
        t0 = time.perf_counter()
        fn(xi)
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=2000, help="timed single-image passes (median reported)")
    parser.add_argument("--threads", type=int, default=1, help="torch intra-op threads")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)

    data = texture.synthetic_contacts(n_per_class=30, seed=0)
    model = texture.train_classifier(data, seed=0, epochs=2)  # trained weights (BN statistics set)
    x = torch.from_numpy(texture.synthetic_contacts(n_per_class=20, seed=1).images.astype(np.float32))
    warnings.filterwarnings("ignore", category=torch.jit.TracerWarning)  # input checks become constants
    with torch.no_grad():
        frozen = torch.jit.freeze(torch.jit.trace(model.eval(), x[:1]))
        torch.testing.assert_close(frozen(x), model(x), rtol=1e-5, atol=1e-6)  # same numbers first
        full = texture.TextureNet(width_divisor=1).eval()
        t_ours = median_time(model, x, args.repeat)
        t_peer = median_time(frozen, x, args.repeat)
        t_full = median_time(full, x, max(20, args.repeat // 50))
    print(f"torch {torch.__version__} (CPU, {torch.get_num_threads()} thread(s)), median of {args.repeat} single-image passes")
    print(f"ours  TextureNet ÷32, eager + input checks : {t_ours * 1e6:8.1f} µs")
    print(f"peer  same weights, torch.jit trace+freeze : {t_peer * 1e6:8.1f} µs")
    print(f"ratio ours / peer                          : {t_ours / t_peer:8.2f}")
    print(f"scale full-size network (÷1), eager        : {t_full * 1e6:8.1f} µs  ({t_full / t_ours:.0f}× ours)")


if __name__ == "__main__":
    main()
