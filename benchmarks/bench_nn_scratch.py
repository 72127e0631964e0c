"""Forward + backward time of adherent_lite.nn_scratch vs torch autograd on CPU (same MLP, same batch).

Run:  python benchmarks/bench_nn_scratch.py [--repeat 200] [--threads 1]

For each network (sizes from the thesis chapters) and dtype (float64, float32) it times one MSE
loss-and-gradient evaluation — forward pass, loss, backward pass — with our numpy code and with
torch (``F.linear`` layers, ``loss.backward()``), both on the same weights and the same batch, and
prints the median times and the ratio ours / torch (> 1: torch is faster).

``--threads`` (default 1) sets both numpy's BLAS threads (through the environment, before numpy is
imported) and ``torch.set_num_threads``: a like-for-like comparison. On a small, shared machine
multi-threaded runs of these small matrices are dominated by thread synchronization (torch at 2
threads was measured 40x slower than at 1 on a loaded 2-core VM), so compare thread counts with care.
"""

from __future__ import annotations

import argparse
import os
import sys
import time


def _threads_from_argv(argv) -> int:
    for i, arg in enumerate(argv):
        if arg == "--threads" and i + 1 < len(argv):
            return int(argv[i + 1])
        if arg.startswith("--threads="):
            return int(arg.split("=", 1)[1])
    return 1


if __name__ == "__main__":  # BLAS thread counts must be fixed before numpy is imported
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(_threads_from_argv(sys.argv[1:]))

import numpy as np  # noqa: E402
import torch  # noqa: E402
import torch.nn.functional as F  # noqa: E402

from adherent_lite import nn_scratch  # noqa: E402

CASES = [  # (label, sizes, activation, batch)
    ("iCub leg FK (this chapter)", [6, 64, 64, 3], "tanh", 64),
    ("PPO policy 512-128 (thesis ch. 4)", [62, 512, 128, 23], "relu", 512),
    ("MANN motion net 3x512 (thesis ch. 5)", [137, 512, 512, 512, 101], "elu", 32),
]
TORCH_ACT = {"tanh": torch.tanh, "relu": F.relu, "elu": F.elu, "sigmoid": torch.sigmoid, "linear": lambda z: z}


def median_time(fn, repeat: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def bench_case(sizes, activation, batch, dtype, repeat):
    rng = np.random.default_rng(0)
    mlp = nn_scratch.MLP(sizes, activation=activation, seed=0, dtype=dtype)
    X = rng.normal(size=(batch, sizes[0])).astype(dtype)
    Y = rng.normal(size=(batch, sizes[-1])).astype(dtype)

    leaves = [(torch.tensor(W, requires_grad=True), torch.tensor(b, requires_grad=True)) for W, b in mlp.params]
    Xt, Yt = torch.from_numpy(X), torch.from_numpy(Y)
    act = TORCH_ACT[activation]

    def ours():
        return nn_scratch.mse_loss_and_grads(mlp, X, Y)

    def theirs():
        for W, b in leaves:
            W.grad = b.grad = None
        a = Xt
        for l, (W, b) in enumerate(leaves):
            a = F.linear(a, W, b)
            if l < len(leaves) - 1:
                a = act(a)
        loss = ((a - Yt) ** 2).sum(dim=1).mean()
        loss.backward()
        return loss

    # same numbers first (so the comparison is like for like)
    loss, grads = ours()
    loss_t = theirs().item()
    tol = 1e-10 if dtype is np.float64 else 1e-4
    assert abs(loss - loss_t) <= tol * abs(loss_t), (loss, loss_t)
    for (gW, _), (W, _) in zip(grads, leaves):
        np.testing.assert_allclose(gW, W.grad.numpy(), rtol=100 * tol, atol=100 * tol * np.abs(gW).max())
    # two alternating rounds, best median of each: less sensitive to load drift on a shared machine
    t_ours, t_theirs = [], []
    for _ in range(2):
        t_ours.append(median_time(ours, repeat))
        t_theirs.append(median_time(theirs, repeat))
    return min(t_ours), min(t_theirs)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=200, help="timed repetitions per case (median reported)")
    parser.add_argument("--threads", type=int, default=1, help="BLAS and torch threads (default 1)")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    blas = os.environ.get("OPENBLAS_NUM_THREADS", "default")
    print(f"numpy {np.__version__} (BLAS threads: {blas}), "
          f"torch {torch.__version__} (CPU, {torch.get_num_threads()} threads)")
    print(f"best of 2 medians of {args.repeat} runs of one forward + MSE + backward\n")
    header = (f"{'network':40s} {'sizes':26s} {'batch':>5s} {'dtype':>7s} "
              f"{'ours ms':>9s} {'torch ms':>9s} {'ours/torch':>10s}")
    print(header)
    print("-" * len(header))
    for label, sizes, activation, batch in CASES:
        for dtype in (np.float64, np.float32):
            t_ours, t_torch = bench_case(sizes, activation, batch, dtype, args.repeat)
            print(
                f"{label:40s} {str(sizes):26s} {batch:5d} {np.dtype(dtype).name:>7s} "
                f"{1e3 * t_ours:9.3f} {1e3 * t_torch:9.3f} {t_ours / t_torch:10.2f}"
            )


if __name__ == "__main__":
    main()
