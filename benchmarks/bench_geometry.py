"""Speed and memory of the geometry and conformal kernels, against baselines in the same run.

Prints M pose pairs/s of ``geodesic_score`` and of the scipy ``Rotation`` route
(``(Ra^-1 Rb).magnitude()`` plus the centre distance), their ratio, the time of
``conformal_quantile`` on 1e7 scores against a full ``np.sort`` and the peak extra memory
of each kernel relative to its inputs (tracemalloc sees numpy's allocations).

Targets on the 2-core CI machine, single thread: >= 10 M pairs/s, >= 20x the scipy route,
quantile of 1e7 scores < 0.3 s, extra memory <= 2x the inputs.

Usage: python benchmarks/bench_geometry.py [--sizes 1e6 1e7] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import time
import tracemalloc

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from egocp.conformal import conformal_quantile  # noqa: E402
from egocp.geometry import Poses, geodesic_score  # noqa: E402


def best_time(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def peak_extra_bytes(fn) -> int:
    tracemalloc.start()
    tracemalloc.reset_peak()
    fn()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak


def scipy_route(a: Poses, b: Poses) -> np.ndarray:
    theta = (Rotation.from_matrix(a.R).inv() * Rotation.from_matrix(b.R)).magnitude()
    return np.sqrt(theta**2 + ((a.c - b.c) ** 2).sum(axis=1))


def make_pairs(n: int, seed: int = 0) -> tuple[Poses, Poses]:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(2, n, 4))
    q /= np.linalg.norm(q, axis=2, keepdims=True)
    from egocp.geometry.so3 import _unit_quat_to_matrix

    a = Poses(_unit_quat_to_matrix(q[0]), rng.normal(size=(n, 3)), validate=False)
    b = Poses(_unit_quat_to_matrix(q[1]), rng.normal(size=(n, 3)), validate=False)
    return a, b


def bench_scores(n: int, repeats: int, scipy_n: int) -> None:
    a, b = make_pairs(n)
    t_ours = best_time(lambda: geodesic_score(a, b), repeats)
    sa, sb = a[:scipy_n], b[:scipy_n]
    t_scipy = best_time(lambda: scipy_route(sa, sb), 2 if scipy_n <= 1e6 else 1) * (n / scipy_n)
    err = np.abs(geodesic_score(sa, sb) - scipy_route(sa, sb)).max()
    inputs = a.R.nbytes + a.c.nbytes + b.R.nbytes + b.c.nbytes
    extra = peak_extra_bytes(lambda: geodesic_score(a, b))
    print(f"geodesic_score  N={n:.0e}: {n / t_ours / 1e6:7.2f} M pairs/s | scipy route "
          f"{n / t_scipy / 1e6:6.2f} M pairs/s (timed on {scipy_n:.0e}) | ratio {t_scipy / t_ours:6.1f}x "
          f"| max |diff| {err:.1e} | extra memory {extra / inputs:.2f}x inputs (output included)")


def bench_quantile(n: int, repeats: int) -> None:
    s = np.random.default_rng(1).lognormal(size=n)
    t_q = best_time(lambda: conformal_quantile(s, 0.1), repeats)
    t_sort = best_time(lambda: np.sort(s), repeats)
    extra = peak_extra_bytes(lambda: conformal_quantile(s, 0.1))
    print(f"conformal_quantile N={n:.0e}: {t_q:.3f} s | full np.sort {t_sort:.3f} s | ratio "
          f"{t_sort / t_q:.1f}x | extra memory {extra / s.nbytes:.2f}x inputs")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=float, nargs="+", default=[1e6, 1e7])
    ap.add_argument("--quantile-size", type=float, default=1e7)
    ap.add_argument("--scipy-size", type=float, default=1e7,
                    help="most pairs the (slow) scipy route is timed on; its rate is scaled to N")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    for n in args.sizes:
        bench_scores(int(n), args.repeats, int(min(n, args.scipy_size)))
    bench_quantile(int(args.quantile_size), args.repeats)


if __name__ == "__main__":
    main()
