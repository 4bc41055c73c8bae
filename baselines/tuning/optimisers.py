"""Derivative-free optimisers over a box: particle swarm optimisation (the fuzzy-hybrid paper's "GDO",
eqs 47–51) and SPSA.

Both minimise; both draw every random number from the ``np.random.Generator`` they are given, so a run is
reproducible from its seed.

Particle swarm (:func:`pso`), the fuzzy-hybrid paper's eqs 47–51 with the constriction coefficient of Clerc and
Kennedy::

    V ← χ (V + c1 r1 (P − X) + c2 r2 (G − X)),   X ← X + V                        (eqs 47, 48)
    χ = 2 / |2 − φ − sqrt(φ² − 4φ)|,   φ = c1 + c2 > 4                                (eqs 49, 50)

r1, r2 ~ U(0, 1) per particle and dimension, P each particle's best position, G the swarm's best; a particle's
memory P is replaced only by a strictly better position (eq 51, for a cost to minimise). c1 = c2 = 2.05 give
χ ≈ 0.7298 (the paper prints eq 49 without the absolute value: for φ > 4 the denominator is negative). Positions
are kept in the box (a particle that leaves it is put back on the wall and that velocity component zeroed),
velocities are clamped to half the box width. The swarm starts uniformly in the box, with ``x0`` (e.g. the seed
gains) as its first particle, so the result is never worse than ``x0``. The objective is called once per
iteration on the whole swarm (vectorised: ``f(X)`` with X of shape (particles, d)).

SPSA (:func:`spsa`, Spall 1998): at iteration k with a_k = a / (k + 1 + A)^α, c_k = c / (k + 1)^γ
(α = 0.602, γ = 0.101) and Δ_k a vector of independent ±1 (Rademacher) draws::

    ĝ_k = (f(x + c_k Δ_k) − f(x − c_k Δ_k)) / (2 c_k) · Δ_k⁻¹,   x ← clip(x − a_k ĝ_k, lo, hi)

Two evaluations per iteration whatever the dimension. Unless given, ``a`` is set from the first gradient
estimates so that the first step moves each coordinate by about ``step0``; A = 10 % of the iterations.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np


@dataclasses.dataclass
class OptimResult:
    """Result of a minimisation: the best point found and its cost, and the history per iteration."""

    x: np.ndarray
    cost: float
    history: list[dict[str, float]]
    evaluations: int


def _box(lo: np.ndarray, hi: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The bounds as flat float arrays, after checking them and the generator (``ValueError`` otherwise)."""
    lo, hi = np.asarray(lo, dtype=np.float64).ravel(), np.asarray(hi, dtype=np.float64).ravel()
    if lo.shape != hi.shape or lo.size == 0 or not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))) or np.any(
            lo >= hi):
        raise ValueError(f"bounds must be finite with lo < hi and the same shape, got lo={lo}, hi={hi}")
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy Generator (np.random.default_rng(seed)), got {type(rng).__name__}")
    return lo, hi


def constriction(c1: float, c2: float) -> float:
    """Clerc's constriction coefficient χ = 2/|2 − φ − sqrt(φ² − 4φ)|, φ = c1 + c2 > 4 (the fuzzy-hybrid paper's
    eqs 49, 50)."""
    phi = c1 + c2
    if not phi > 4.0:
        raise ValueError(f"the constriction coefficient needs c1 + c2 > 4 (the fuzzy-hybrid paper's eq 50), got "
                         f"{phi}")
    return 2.0 / abs(2.0 - phi - math.sqrt(phi * phi - 4.0 * phi))


def pso(f: Callable[[np.ndarray], np.ndarray], lo: np.ndarray, hi: np.ndarray, rng: np.random.Generator,
        n_particles: int = 16, iterations: int = 20, x0: np.ndarray | None = None, c1: float = 2.05,
        c2: float = 2.05, progress: Callable[[int, float], None] | None = None) -> OptimResult:
    """Minimise ``f`` over the box [lo, hi] with a particle swarm (module docstring).

    :param f: vectorised objective, (P, d) → (P,); non-finite values count as +inf.
    :param lo: lower bounds (d,). :param hi: upper bounds (d,).
    :param rng: the generator of every random draw.
    :param n_particles: swarm size (≥ 2).
    :param iterations: number of velocity/position updates (the swarm is evaluated iterations + 1 times).
    :param x0: an optional start point (d,) placed as particle 0.
    :param c1: cognitive acceleration. :param c2: social acceleration (c1 + c2 > 4).
    :param progress: called as ``progress(iteration, best_cost)`` after each evaluation of the swarm.
    """
    lo, hi = _box(lo, hi, rng)
    if int(n_particles) < 2 or int(iterations) < 0:
        raise ValueError(f"need n_particles >= 2 and iterations >= 0, got {n_particles}, {iterations}")
    chi = constriction(c1, c2)
    d, p = lo.size, int(n_particles)
    width = hi - lo
    x = lo + rng.uniform(size=(p, d)) * width
    if x0 is not None:
        x[0] = np.clip(np.asarray(x0, dtype=np.float64).ravel(), lo, hi)
    v = rng.uniform(-0.5, 0.5, size=(p, d)) * width * 0.2
    vmax = 0.5 * width

    def evaluate(pos: np.ndarray) -> np.ndarray:
        out = np.asarray(f(pos), dtype=np.float64).reshape(-1)
        if out.shape != (p,):
            raise ValueError(f"the objective must return one cost per particle, shape ({p},); got {out.shape}")
        return np.where(np.isfinite(out), out, np.inf)

    fx = evaluate(x)
    best_x, best_f = x.copy(), fx.copy()
    g = int(np.argmin(best_f))
    history = [{"iteration": 0, "best": float(best_f[g]), "mean": float(np.mean(fx[np.isfinite(fx)]))
                if np.any(np.isfinite(fx)) else math.inf, "x": best_x[g].tolist()}]
    if progress:
        progress(0, float(best_f[g]))
    for it in range(1, int(iterations) + 1):
        r1, r2 = rng.uniform(size=(p, d)), rng.uniform(size=(p, d))
        v = chi * (v + c1 * r1 * (best_x - x) + c2 * r2 * (best_x[g] - x))
        v = np.clip(v, -vmax, vmax)
        x = x + v
        out = (x < lo) | (x > hi)
        x = np.clip(x, lo, hi)
        v[out] = 0.0
        fx = evaluate(x)
        better = fx < best_f  # eq 51: the memory changes only for a strictly better position
        best_x[better], best_f[better] = x[better], fx[better]
        g = int(np.argmin(best_f))
        finite = fx[np.isfinite(fx)]
        history.append({"iteration": it, "best": float(best_f[g]),
                        "mean": float(np.mean(finite)) if finite.size else math.inf, "x": best_x[g].tolist()})
        if progress:
            progress(it, float(best_f[g]))
    return OptimResult(best_x[g].copy(), float(best_f[g]), history, p * (int(iterations) + 1))


def spsa(f: Callable[[np.ndarray], float], x0: np.ndarray, lo: np.ndarray, hi: np.ndarray,
         rng: np.random.Generator, iterations: int = 30, a: float | None = None, c: float = 0.1,
         step0: float = 0.1, alpha: float = 0.602, gamma: float = 0.101, big_a: float | None = None,
         progress: Callable[[int, float], None] | None = None) -> OptimResult:
    """Minimise a (possibly noisy) ``f`` from ``x0`` in the box [lo, hi] by SPSA (module docstring).

    :param f: objective, (d,) → float.
    :param x0: start (d,). :param lo: lower bounds (d,). :param hi: upper bounds (d,).
    :param rng: the generator of the ±1 perturbations.
    :param iterations: number of gradient steps (2 evaluations each).
    :param a: step-size numerator (``None``: calibrated so that the first step is about ``step0``).
    :param c: perturbation size numerator (same unit as x).
    :param step0: target size of the first step when ``a`` is calibrated.
    :param alpha: step-size decay exponent. :param gamma: perturbation decay exponent.
    :param big_a: stability constant A (``None``: 10 % of ``iterations``).
    :param progress: called as ``progress(iteration, estimate)`` with the mean of the two evaluations.

    The result's ``x`` is the final iterate and ``cost`` the mean of its last two evaluations (an estimate);
    evaluate it again where the exact figure matters.
    """
    lo, hi = _box(lo, hi, rng)
    x = np.clip(np.asarray(x0, dtype=np.float64).ravel(), lo, hi)
    if x.shape != lo.shape:
        raise ValueError(f"x0 has shape {x.shape}, the bounds {lo.shape}")
    iterations = int(iterations)
    if iterations < 1 or not c > 0:
        raise ValueError(f"need iterations >= 1 and c > 0, got {iterations}, {c}")
    big_a = 0.1 * iterations if big_a is None else float(big_a)
    evaluations = 0

    def gradient(k: int, point: np.ndarray) -> tuple[np.ndarray, float]:
        nonlocal evaluations
        ck = c / (k + 1) ** gamma
        delta = rng.choice(np.array([-1.0, 1.0]), size=point.size)
        f_plus = float(f(np.clip(point + ck * delta, lo, hi)))
        f_minus = float(f(np.clip(point - ck * delta, lo, hi)))
        evaluations += 2
        return (f_plus - f_minus) / (2.0 * ck) / delta, 0.5 * (f_plus + f_minus)

    history: list[dict[str, float]] = []
    for k in range(iterations):
        g, estimate = gradient(k, x)
        if not np.all(np.isfinite(g)):
            g = np.zeros_like(g)
        if a is None:  # calibrate on the first estimate: the first step moves a coordinate by ~step0
            scale = float(np.mean(np.abs(g)))
            a = step0 * (1.0 + big_a) ** alpha / scale if scale > 0 else step0
        ak = a / (k + 1 + big_a) ** alpha
        x = np.clip(x - ak * g, lo, hi)
        history.append({"iteration": k, "estimate": estimate, "step": float(ak), "x": x.tolist()})
        if progress:
            progress(k, estimate)
    return OptimResult(x, history[-1]["estimate"], history, evaluations)


__all__ = ["OptimResult", "constriction", "pso", "spsa"]
