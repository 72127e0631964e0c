"""Benchmark of the parallel push-recovery evaluations against the serial ones (thesis §4.3.3 protocols).

The same Fig. 4.5 grid (``evaluate_planar_pushes`` of the shipped policy: 3 magnitudes x 4 directions x
``--trials`` initial states) runs with ``workers=1`` (one environment, this process) and with
``workers=N`` (this process and N - 1 forked ones, trials handed out one at a time), alternately, and
the best wall time of each is kept. The results are checked to be identical; the ratio is the speed-up.
Wall time, not CPU time: the point of workers is to use more than one core, so run it on an idle
machine (other work on the cores lowers the ratio).

Run: ``python benchmarks/bench_parallel_eval.py [--workers 2] [--trials 1] [--repeat 2]``.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from adherent_lite.envs import evaluate_planar_pushes, load_pretrained_push_policy


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--trials", type=int, default=1)
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args(argv)
    policy = load_pretrained_push_policy()
    grid = dict(magnitudes=[100, 200, 300], directions=4, trials=args.trials, seed=0, progress=False)
    best = {1: np.inf, args.workers: np.inf}
    results = {}
    for _ in range(args.repeat):
        for w in best:
            t = time.perf_counter()
            results[w] = evaluate_planar_pushes(policy, workers=w, **grid)
            best[w] = min(best[w], time.perf_counter() - t)
    assert np.array_equal(results[1].fall_times, results[args.workers].fall_times, equal_nan=True)
    n = results[1].success.size
    print(f"planar-push grid, {n} trials of <= 7 s (shipped policy), {os.cpu_count()} CPU(s):")
    print(f"  workers=1            {best[1]:6.2f} s  ({best[1] / n:.2f} s per trial)")
    print(f"  workers={args.workers:<2d}           {best[args.workers]:6.2f} s")
    print(f"  speed-up (serial / parallel): {best[1] / best[args.workers]:.2f}x, identical results")


if __name__ == "__main__":
    main()
