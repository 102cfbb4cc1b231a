"""One RLS step (eq 2.51) at 125, 1024 and 3125 parameters: the whole-matrix kernel
against the one-sweep large-L pass (``nimc_toolbox/fuzzy/_rls_kernels.py``).

Run: ``python benchmarks/bench_rls.py`` (one BLAS thread; prints a Markdown table).

Before any time is reported, each variant runs the same 20 steps from the same state
(forgetting 0.99, the wind-up guard checked every step) and the results are checked:
finite; the default step bit for bit the step before; the forced one sweep bit for bit
above ``FUSED_MIN`` (both ``dger``) and within 1e-9 relative at and below it (there the
step before is numpy's outer product); ``HALF_READ`` (which sums ``Q p`` in another
order) within 1e-9 relative. The variants are timed in alternation
(best of 9 rounds), so a change of machine load hits them alike.
"""

from __future__ import annotations

import time
import warnings

import numpy as np
from common import NotTrackingError, print_table
from threadpoolctl import threadpool_limits

from nimc_toolbox.fuzzy import _rls_kernels, rls_update

VARIANTS = {
    "before": {"FUSED_MIN": 10**9, "HALF_READ": False, "BLOCK_BYTES": 2**62},
    "default": {"FUSED_MIN": _rls_kernels.FUSED_MIN, "HALF_READ": False, "BLOCK_BYTES": 2**20},
    "one sweep (dger) forced": {"FUSED_MIN": 0, "HALF_READ": False, "BLOCK_BYTES": 2**20},
    "one sweep + dsymv forced": {"FUSED_MIN": 0, "HALF_READ": True, "BLOCK_BYTES": 2**20},
}
"""The variants timed at every L. "before": the whole-matrix step (numpy's outer product
at and below ``FUSED_MIN``, ``dger`` above, then ``Q *= 1/lam``); "default": what
``rls_update`` does (the one sweep above ``FUSED_MIN``, numpy's outer product by blocks
above 512); the one sweep (a ``dger`` by blocks) forced at every L, with and without
``dsymv``."""


def _use(variant: str) -> None:
    for name, value in VARIANTS[variant].items():
        setattr(_rls_kernels, name, value)


def _problem(L: int, rng: np.random.Generator):
    A = rng.standard_normal((L, L))
    Q = np.ascontiguousarray(A @ A.T / L + np.eye(L))
    ps = rng.random((16, L))
    ps /= ps.sum(axis=1, keepdims=True)  # basis rows sum to one
    return Q, ps, 10.0 * float(np.trace(Q))


def _checked(L: int, rng: np.random.Generator, default_fused_min: int) -> None:
    """Run every variant 20 steps from one state; raise unless they did the same work."""
    Q0, ps, max_trace = _problem(L, rng)
    out = {}
    for v in VARIANTS:
        _use(v)
        Q, theta = Q0.copy(), np.zeros(L)
        for k in range(20):
            rls_update(theta, Q, ps[k % 16], 1.0, 0.99, max_trace)
        if not (np.isfinite(Q).all() and np.isfinite(theta).all()):
            raise NotTrackingError(f"rls_update at L={L}, {v}: non-finite result")
        out[v] = Q, theta
    ref, new, forced, half = (out[v] for v in VARIANTS)
    if not all(np.array_equal(a, b) for a, b in zip(ref, new, strict=True)):
        raise NotTrackingError(f"L={L}: the default step is not bit for bit the one before")
    # above FUSED_MIN the step before is dger too: the same bits; at and below it numpy's
    # outer product (no fused multiply-add), so round-off apart
    if L > default_fused_min:
        same = all(np.array_equal(a, b) for a, b in zip(ref, forced, strict=True))
    else:
        same = all(np.allclose(a, b, rtol=1e-9, atol=0) for a, b in zip(ref, forced, strict=True))
    if not all(np.allclose(a, b, rtol=1e-9, atol=0) for a, b in zip(ref, half, strict=True)):
        same = False
    if not same:
        raise NotTrackingError(f"L={L}: the one-sweep pass is not the whole-matrix step")
    if not all(np.allclose(a, b, rtol=1e-9, atol=0) for a, b in zip(ref, half, strict=True)):
        raise NotTrackingError(f"L={L}: the dsymv variant is not Q p to 1e-9")


def _times(L: int, lam: float, rng: np.random.Generator, steps: int) -> dict[str, float]:
    """Seconds per step of each variant, best of 9 alternating rounds of ``steps``."""
    Q0, ps, max_trace = _problem(L, rng)
    state = {v: (Q0.copy(), np.zeros(L)) for v in VARIANTS}
    best = dict.fromkeys(VARIANTS, np.inf)
    for _ in range(9):
        for v in VARIANTS:
            _use(v)
            Q, theta = state[v]
            t = time.perf_counter()
            for k in range(steps):
                rls_update(theta, Q, ps[k % 16], 1.0, lam, max_trace)
            best[v] = min(best[v], (time.perf_counter() - t) / steps)
    return best


def main() -> list[tuple[str, float, str, str]]:
    rng = np.random.default_rng(0)
    default = {k: getattr(_rls_kernels, k) for k in ("FUSED_MIN", "HALF_READ", "BLOCK_BYTES")}
    rows = []
    try:
        for L, steps, unit, f in (
            (125, 2000, "µs", 1e6),
            (1024, 50, "ms", 1e3),
            (3125, 5, "ms", 1e3),
        ):
            _checked(L, rng, default["FUSED_MIN"])
            for lam in (1.0, 0.99):
                t = _times(L, lam, rng, steps)
                for v, s in t.items():
                    rows.append((f"L={L}, lam={lam}, {v}", s * f, unit, ""))
                base = t["before"]
                rows.append(
                    (
                        f"L={L}, lam={lam}, before / default",
                        base / t["default"],
                        "×",
                        "",
                    )
                )
        Q = _problem(3125, rng)[0]
        scratch = np.empty_like(Q)
        t = min(_copy(scratch, Q) for _ in range(7))
        rows.append(("np.copyto of Q (3125², read + write once)", t * 1e3, "ms", ""))
    finally:
        for k, v in default.items():
            setattr(_rls_kernels, k, v)
    return rows


def _copy(dst: np.ndarray, src: np.ndarray) -> float:
    t = time.perf_counter()
    np.copyto(dst, src)
    return time.perf_counter() - t


if __name__ == "__main__":
    warnings.simplefilter("ignore")  # the wind-up guard may act
    with threadpool_limits(1):
        print_table(main())
