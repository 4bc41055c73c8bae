"""The study's statistics: means with 95% confidence intervals and paired comparisons on the same seeds.

- :func:`mean_ci`: mean ± the half-width of the two-sided t interval, ``t_{0.975, n−1} · s/√n`` (s: sample standard
  deviation, ddof 1; scipy.stats.t). Seeds are independent episodes, so the t interval is the textbook choice; it
  assumes the mean is roughly normal, which 5 seeds cannot check — read it as an indication of spread.
- :func:`paired_test`: a controller against another on the *same* evaluation seeds (each seed fixes the
  disturbance draw, so the difference removes the seed-to-seed variation). Two tests on the differences:

  * the paired t-test (``scipy.stats.ttest_rel``) — the primary test, used for the Holm correction and the
    "significant" verdict: with the quick profile's 5 seeds it is the only one that can reach p < 0.05;
  * the Wilcoxon signed-rank test (``scipy.stats.wilcoxon``, exact distribution for small n) — reported beside it
    because it does not assume normal differences, but its smallest two-sided p with n seeds is 2/2ⁿ (0.0625 for
    n = 5), so with few seeds it can never be significant; it is meaningful for the full profile's 20 seeds.

  A scenario with no random draw (nominal, constant, time-varying, payload on the PyBullet plant) gives the same
  episode for every seed: both samples are constant, the difference is exact and there is nothing to test; such a
  comparison is flagged ``deterministic`` (its p-values are NaN by definition, shown as "—") and left out of the
  Holm family.

- :func:`holm`: Holm's step-down correction of a family of p-values (the comparisons of one pair of controllers on
  one robot across the scenarios), controlling the family-wise error rate at α.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

#: confidence level of every interval
LEVEL = 0.95
#: significance level of the paired tests (after Holm's correction)
ALPHA = 0.05


def _values(x: Sequence[float], what: str = "values") -> np.ndarray:
    arr = np.asarray(x, dtype=np.float64).ravel()
    if arr.size < 2:
        raise ValueError(f"{what}: a confidence interval needs at least 2 values, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be finite; got {arr.tolist()}")
    return arr


def mean_ci(x: Sequence[float], level: float = LEVEL) -> tuple[float, float]:
    """``(mean, half_width)`` of the two-sided ``level`` t confidence interval of the mean of ``x`` (n ≥ 2)."""
    from scipy import stats

    arr = _values(x)
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level}")
    n = arr.size
    half = float(stats.t.ppf(0.5 + level / 2, n - 1) * arr.std(ddof=1) / math.sqrt(n))
    return float(arr.mean()), half


@dataclasses.dataclass(frozen=True)
class PairedResult:
    """``a`` against ``b`` on the same seeds: ``diff = a − b`` (mean and CI half-width), the paired t-test's p, the
    Wilcoxon signed-rank p, n, and (after :func:`holm`) the corrected p of the t-test. ``deterministic``: both
    samples are constant (every seed gave the same episode): no test, the p-values are NaN."""

    n: int
    mean_a: float
    mean_b: float
    diff: float
    diff_ci: float
    p_t: float
    p_wilcoxon: float
    p_holm: float = math.nan
    deterministic: bool = False

    @property
    def relative(self) -> float:
        """``diff / mean_b`` (−0.3: a is 30% lower than b); ``inf`` sign-preserving when b's mean is 0."""
        if self.mean_b == 0:
            return 0.0 if self.diff == 0 else math.copysign(math.inf, self.diff)
        return self.diff / self.mean_b

    def significant(self, alpha: float = ALPHA) -> bool:
        """The Holm-corrected paired t-test rejects "no difference" at ``alpha`` (never for a deterministic pair)."""
        return bool(not self.deterministic and self.p_holm < alpha)


def paired_test(a: Sequence[float], b: Sequence[float]) -> PairedResult:
    """Paired comparison of ``a`` and ``b`` (one value per seed, same seed order; module docstring).

    Identical samples give p = 1 for both tests (no difference to test), not NaN.
    """
    from scipy import stats

    xa, xb = _values(a, "a"), _values(b, "b")
    if xa.shape != xb.shape:
        raise ValueError(f"paired samples must have the same length, got {xa.size} and {xb.size}")
    d = xa - xb
    diff, half = mean_ci(d)
    if np.all(xa == xa[0]) and np.all(xb == xb[0]):
        return PairedResult(int(d.size), float(xa.mean()), float(xb.mean()), diff, half, math.nan, math.nan,
                            math.nan, deterministic=True)
    if np.all(d == 0):
        p_t = p_w = 1.0
    elif np.all(d == d[0]):  # constant non-zero difference: zero variance, the t statistic is infinite
        p_t = 0.0
        p_w = float(stats.wilcoxon(d).pvalue)
    else:
        p_t = float(stats.ttest_rel(xa, xb).pvalue)
        p_w = float(stats.wilcoxon(d).pvalue)
    return PairedResult(int(d.size), float(xa.mean()), float(xb.mean()), diff, half, p_t, p_w)


def holm(p: Sequence[float]) -> np.ndarray:
    """Holm's step-down adjusted p-values: sort ascending, p₍ᵢ₎ · (m − i), running maximum, capped at 1."""
    arr = np.asarray(p, dtype=np.float64)
    if arr.ndim != 1 or not np.all((arr >= 0) & (arr <= 1)):
        raise ValueError(f"p-values must be a 1-D list of numbers in [0, 1], got {list(p)}")
    m = arr.size
    order = np.argsort(arr, kind="stable")
    adj = np.maximum.accumulate(arr[order] * (m - np.arange(m)))
    out = np.empty(m)
    out[order] = np.minimum(adj, 1.0)
    return out


def with_holm(results: Sequence[PairedResult]) -> list[PairedResult]:
    """``results`` with ``p_holm`` set by :func:`holm` over their t-test p-values (one family; deterministic
    comparisons are not tests and stay out of it)."""
    tested = [i for i, r in enumerate(results) if not r.deterministic]
    adj = holm([results[i].p_t for i in tested]) if tested else []
    out = list(results)
    for i, a in zip(tested, adj, strict=True):
        out[i] = dataclasses.replace(results[i], p_holm=float(a))
    return out


__all__ = ["ALPHA", "LEVEL", "PairedResult", "holm", "mean_ci", "paired_test", "with_holm"]
