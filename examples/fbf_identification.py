"""Learning a plant inverse as an FBF expansion
============================================

Learn a plant inverse as a fuzzy basis function expansion (§2.4-2.5, §4.1.1).

The inverted pendulum of eq 4.1 solved for the force gives the inverse
u = phi(theta, theta', theta''). This script samples that map, fits a 125-rule FBF
by batch least squares, checks it on fresh points, continues it by RLS, prints a few
linguistic rules, and plots the membership functions (Fig. 4.4) and a slice surface.

Run: ``python examples/fbf_identification.py``
"""

from __future__ import annotations

import numpy as np

from nimc_toolbox.fuzzy import FBFRegressor

M, m, L, G = 1.0, 0.1, 0.25, 9.8  # cart mass, pole mass, pole length, gravity (eq 4.1)
RANGES = [[-0.5, 0.5], [-2.0, 2.0], [-10.0, 10.0]]  # theta (rad), theta' (rad/s), theta''


def inverted_pendulum_inverse(X: np.ndarray) -> np.ndarray:
    """Force u that produces (theta, theta', theta'') in eq 4.1; X of shape (n, 3)."""
    th, dth, ddth = X.T
    s, c = np.sin(th), np.cos(th)
    return ((m + M) * G * s - m * L * s * c * dth**2 - L * (M + m * s**2) * ddth) / c


def main(plot: bool = True, seed: int = 0) -> dict[str, float]:
    rng = np.random.default_rng(seed)
    lo, hi = np.array(RANGES).T
    X_train = rng.uniform(lo, hi, size=(300, 3))  # 300 samples, as in §4.1.1
    X_test = rng.uniform(lo, hi, size=(2000, 3))
    u_train, u_test = inverted_pendulum_inverse(X_train), inverted_pendulum_inverse(X_test)

    model = FBFRegressor(
        input_range=RANGES, feature_names=["theta", "dtheta", "ddtheta"], target_name="u"
    ).fit(X_train, u_train)
    rms = float(np.sqrt(np.mean((model.predict(X_test) - u_test) ** 2)))
    print(f"{model.n_rules_} rules, rank {model.rank_}, cond(P^T P) = {model.cond_:.3g}")
    print(f"fit RMS {model.fit_residual_rms_:.4f}; held-out RMS {rms:.4f}", end=" ")
    print(f"(std of u {u_test.std():.3f})")

    X_more = rng.uniform(lo, hi, size=(2000, 3))
    model.partial_fit(X_more, inverted_pendulum_inverse(X_more))
    rms_rls = float(np.sqrt(np.mean((model.predict(X_test) - u_test) ** 2)))
    print(f"after {model.n_updates_} RLS updates: held-out RMS {rms_rls:.4f}")
    print("\n".join(model.rules()[60:65]))

    if plot:
        import matplotlib.pyplot as plt

        model.plot_membership(0)
        model.plot_surface((0, 2))
        plt.show()
    return {"rms": rms, "rms_rls": rms_rls, "u_std": float(u_test.std())}


if __name__ == "__main__":
    main()
