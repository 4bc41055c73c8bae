"""Metrics of a sampled closed-loop run, shared by every report of the study.

Every function works on sampled signals, all with the same number T of samples:

- ``t``: sample times (s), shape (T,), finite and strictly increasing, T ≥ 2;
- ``e = q_d − q``: tracking error (rad), shape (T, n) — the seeds' sign convention;
- ``q``, ``q_ref``: joint position and reference (rad), shape (T, n);
- ``tau``: joint torque (N·m), shape (T, n);
- ``d_hat``, ``d``: a disturbance observer's estimate and the true disturbance (N·m), shape (T, n).

A 1-D signal of shape (T,) is accepted as one joint (n = 1). Per-joint metrics are returned as float64 arrays of
shape (n,); an overall metric as a Python float. Times (rise, settling, convergence) are measured from ``t[0]``:
crop a record to start at the step or at the disturbance's onset. Inputs that are not finite, have the wrong
number of dimensions or disagree in shape raise ``ValueError`` saying which argument and what was expected.

No metric returns NaN: the degenerate cases (a joint that does not move, a torque with no power, a response
that never settles) have documented values. ``summarize`` bundles them all into a dict; ``METRICS`` gives each
key's unit and formula. Reports quote ``chattering_rate`` as *the* chattering index unless they say otherwise.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy import signal as _signal
from scipy.integrate import trapezoid as _trapezoid  # np.trapezoid needs numpy ≥ 2; pyproject allows 1.26

__all__ = [
    "METRICS",
    "MIN_MOVE",
    "MetricInfo",
    "TRACKING_WINDOW_START",
    "UNITS",
    "chattering_hf_fraction",
    "chattering_rate",
    "dob_convergence_time",
    "dob_rms_error",
    "effort",
    "itae",
    "last_exit_time",
    "max_abs_error",
    "overshoot",
    "rise_time",
    "rms_error",
    "rms_error_after",
    "rms_error_overall",
    "settling_time",
    "steady_state_error",
    "summarize",
]

#: Moves smaller than this (rad) count as "no move": overshoot, rise time and settling time are 0 for that
#: joint (there is no move size to normalise by). 1e-6 rad is ≈ 0.2″, below any joint encoder's resolution.
MIN_MOVE = 1e-6

#: Relative jitter of the sampling step tolerated by the spectral metric (which needs uniform sampling).
_UNIFORM_RTOL = 1e-3


# --------------------------------------------------------------------------------------------- input checks


def _as_time(t) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"t must be a 1-D array of sample times (s), shape (T,); got shape {t.shape}")
    if t.size < 2:
        raise ValueError(f"t needs at least 2 samples; got {t.size}")
    if not np.all(np.isfinite(t)):
        raise ValueError("t must be finite; it contains NaN or inf")
    if not np.all(np.diff(t) > 0):
        raise ValueError("t must be strictly increasing")
    return t


def _as_signal(x, name: str, length: int | None = None, n: int | None = None) -> np.ndarray:
    """``x`` as a float (T, n) array: (T,) becomes (T, 1); checks T and n against the other inputs."""
    try:
        x = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array of shape (T, n); {exc}") from None
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2:
        raise ValueError(f"{name} must have shape (T,) or (T, n); got shape {x.shape}")
    if x.shape[0] < 1 or x.shape[1] < 1:
        raise ValueError(f"{name} is empty (shape {x.shape})")
    if length is not None and x.shape[0] != length:
        raise ValueError(f"{name} has {x.shape[0]} samples but t has {length}; they must match (shape (T, n))")
    if n is not None and x.shape[1] != n:
        raise ValueError(f"{name} has {x.shape[1]} joints but the other signals have {n}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} must be finite; it contains NaN or inf")
    return x


def _as_signal_or_constant(x, name: str, length: int, n: int) -> np.ndarray:
    """Like ``_as_signal`` but also accepts a constant value of shape (n,), broadcast to (T, n)."""
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 1 and arr.shape[0] == n and arr.shape[0] != length:
        arr = np.broadcast_to(arr, (length, n))
    return _as_signal(arr, name, length, n)


def _as_reference(q_ref, length: int, n: int) -> np.ndarray:
    """The final reference value (n,) from a (T, n) / (T,) reference, or an (n,) final value directly."""
    arr = np.asarray(q_ref, dtype=float)
    if arr.ndim == 1 and arr.shape[0] == n and length != n:
        final = arr
    elif arr.ndim == 0 and n == 1:
        final = arr.reshape(1)
    else:
        final = _as_signal(arr, "q_ref", length, n)[-1]
    if not np.all(np.isfinite(final)):
        raise ValueError("q_ref must be finite; it contains NaN or inf")
    return final


def _positive(value, name: str, unit: str) -> float:
    value = float(value)
    if not np.isfinite(value) or value <= 0:
        raise ValueError(f"{name} must be a finite number > 0 ({unit}); got {value}")
    return value


def _interp_time(t0: float, t1: float, y0: float, y1: float, level: float) -> float:
    """Time at which the segment (t0, y0)–(t1, y1) crosses ``level`` (linear interpolation)."""
    if y1 == y0:
        return t1
    return t0 + (level - y0) / (y1 - y0) * (t1 - t0)


def _first_reach(t: np.ndarray, y: np.ndarray, level: float) -> float | None:
    """First time y reaches ``level`` from below (y[0] ≥ level gives t[0]); None if it never does."""
    hit = np.flatnonzero(y >= level)
    if hit.size == 0:
        return None
    k = int(hit[0])
    if k == 0:
        return float(t[0])
    return _interp_time(t[k - 1], t[k], y[k - 1], y[k], level)


def last_exit_time(t, dev, band: float) -> float:
    """Time (from t[0], s) after which |dev| stays ≤ band.

    0 if it is always inside; the run length t[-1] − t[0] if the last sample is outside; otherwise the band
    crossing interpolated between the last sample outside and the next one (the rule of :func:`settling_time`).
    """
    t, dev = np.asarray(t, dtype=np.float64), np.asarray(dev, dtype=np.float64)
    outside = np.flatnonzero(np.abs(dev) > band)
    if outside.size == 0:
        return 0.0
    k = int(outside[-1])
    if k == t.size - 1:
        return float(t[-1] - t[0])
    level = band if dev[k] > band else -band
    return _interp_time(t[k], t[k + 1], dev[k], dev[k + 1], level) - float(t[0])


# ------------------------------------------------------------------------------------------ error metrics


def rms_error(e) -> np.ndarray:
    """Root-mean-square error per joint (rad): ``rms_j = sqrt(mean_k e[k, j]²)``.

    The mean is over samples (sample-weighted; the study samples uniformly). A sine of amplitude A over whole
    periods gives A/√2.
    """
    e = _as_signal(e, "e")
    return np.sqrt(np.mean(e**2, axis=0))


def rms_error_overall(e) -> float:
    """Overall RMS error (rad) over all samples of all joints: ``sqrt(mean_{k,j} e[k, j]²) = sqrt(mean_j rms_j²)``.

    A per-joint figure (comparable with ``rms_error``), not the norm of the error vector (which is √n larger).
    """
    e = _as_signal(e, "e")
    return float(np.sqrt(np.mean(e**2)))


#: start of the tracking window, s from t[0]: what follows the transient of the scenarios' tasks (the P-Rob's
#: 0.5 rad start offset, the PUMA's move start), see :func:`rms_error_after`
TRACKING_WINDOW_START = 1.0


def rms_error_after(t, e, start: float = TRACKING_WINDOW_START) -> float:
    """Overall RMS error (rad) over the samples with t − t[0] ≥ ``start`` (s): the tracking error once the start
    transient is over (:data:`TRACKING_WINDOW_START`). ``ValueError`` if no sample is that late."""
    t = _as_time(t)
    e = _as_signal(e, "e", t.size)
    late = (t - t[0]) >= float(start) - 1e-12
    if not np.any(late):
        raise ValueError(f"no sample at or after {start} s (the run lasts {t[-1] - t[0]:.6g} s)")
    return float(np.sqrt(np.mean(e[late] ** 2)))


def max_abs_error(e) -> np.ndarray:
    """Largest absolute error per joint (rad): ``max_k |e[k, j]|``."""
    e = _as_signal(e, "e")
    return np.max(np.abs(e), axis=0)


def steady_state_error(t, e, window: float | None = None) -> np.ndarray:
    """Steady-state error per joint (rad): the signed mean of e over the last ``window`` seconds.

    ``e_ss,j = mean{ e[k, j] : t[k] ≥ t[-1] − window }``. Default window: the last 10% of the run,
    ``0.1·(t[-1] − t[0])``. The last sample is always included; a window longer than the run uses the whole run.
    The sign is kept (e = q_d − q > 0: the joint stops short of a positive reference); take ``abs`` for a size.
    """
    t = _as_time(t)
    e = _as_signal(e, "e", t.size)
    duration = float(t[-1] - t[0])
    window = 0.1 * duration if window is None else _positive(window, "window", "s")
    mask = t >= t[-1] - window - 1e-9 * duration  # tolerance: a sample exactly on the boundary is in
    return np.mean(e[mask], axis=0)


def itae(t, e) -> np.ndarray:
    """Integral of time-weighted absolute error per joint (rad·s²): ``∫ (t − t[0])·|e| dt``, trapezoidal."""
    t = _as_time(t)
    e = _as_signal(e, "e", t.size)
    return _trapezoid((t - t[0])[:, None] * np.abs(e), t, axis=0)


# ---------------------------------------------------------------------------------- step-response metrics


def _move(q: np.ndarray, final: np.ndarray, min_move: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Start q[0], signed move size final − q[0], and the mask of joints whose |move| ≥ min_move."""
    _positive(min_move, "min_move", "rad")
    start = q[0]
    size = final - start
    return start, size, np.abs(size) >= min_move


def overshoot(q, q_ref, *, min_move: float = MIN_MOVE) -> np.ndarray:
    """Overshoot per joint (%) of a step or point-to-point response.

    With the start ``q0 = q[0]``, the final reference ``r = q_ref[-1]`` and the move ``Δ = r − q0``:
    ``OS_j = 100 · max(0, max_k sign(Δ)·(q[k, j] − r)) / |Δ|`` — the largest excursion beyond the final
    reference in the direction of the move, as a percentage of the move size; 0 if the response never passes r.
    A joint with ``|Δ| < min_move`` (rad, default ``MIN_MOVE``) does not move: its overshoot is 0.

    ``q_ref`` is the reference signal (T, n) (its last row is used) or the final value (n,). An underdamped
    second-order response with damping ratio ζ gives ``100·exp(−ζπ/√(1−ζ²))``.
    """
    q = _as_signal(q, "q")
    final = _as_reference(q_ref, q.shape[0], q.shape[1])
    _, size, moving = _move(q, final, min_move)
    direction = np.sign(size)
    beyond = np.max(direction * (q - final), axis=0)
    out = np.zeros(q.shape[1])
    out[moving] = 100.0 * np.maximum(beyond[moving], 0.0) / np.abs(size[moving])
    return out


def rise_time(t, q, q_ref, *, low: float = 0.1, high: float = 0.9, min_move: float = MIN_MOVE) -> np.ndarray:
    """Rise time per joint (s): from the first time the response covers ``low`` (10%) of the move to the first
    time it covers ``high`` (90%).

    Progress ``y = (q − q0)/Δ`` with ``q0 = q[0]``, ``Δ = q_ref[-1] − q0`` (the reference's move, not the
    response's final value); crossing times are interpolated linearly between samples. A first-order response
    ``1 − exp(−t/T)`` gives ``T·ln 9``. Conventions: a response that never reaches ``high`` within the run gets
    the run length ``t[-1] − t[0]`` (censored, like ``settling_time``); a joint with ``|Δ| < min_move`` gets 0.
    """
    t = _as_time(t)
    q = _as_signal(q, "q", t.size)
    final = _as_reference(q_ref, t.size, q.shape[1])
    if not 0.0 <= low < high <= 1.0:
        raise ValueError(f"need 0 ≤ low < high ≤ 1 (fractions of the move); got low={low}, high={high}")
    start, size, moving = _move(q, final, min_move)
    out = np.zeros(q.shape[1])
    for j in np.flatnonzero(moving):
        y = (q[:, j] - start[j]) / size[j]
        t_low, t_high = _first_reach(t, y, low), _first_reach(t, y, high)
        out[j] = float(t[-1] - t[0]) if t_high is None else t_high - t_low
    return out


def settling_time(t, q, q_ref, *, band: float = 0.02, min_move: float = MIN_MOVE) -> np.ndarray:
    """Settling time per joint (s): the time after which the response stays within ``band`` (2%) of the move
    size around the final reference.

    ``T_s,j = (last time |q[k, j] − r_j| > band·|Δ_j|, interpolated to the band crossing) − t[0]`` with
    ``r = q_ref[-1]``, ``Δ = r − q[0]``. A first-order response ``1 − exp(−t/T)`` gives ``T·ln 50`` (2%).
    Conventions: a response still outside the band at the last sample gets the run length ``t[-1] − t[0]``
    (it never settled within the run); one always inside gets 0; a joint with ``|Δ| < min_move`` gets 0.
    """
    t = _as_time(t)
    q = _as_signal(q, "q", t.size)
    final = _as_reference(q_ref, t.size, q.shape[1])
    band = _positive(band, "band", "fraction of the move")
    _, size, moving = _move(q, final, min_move)
    out = np.zeros(q.shape[1])
    for j in np.flatnonzero(moving):
        dev = np.sign(size[j]) * (q[:, j] - final[j])
        out[j] = last_exit_time(t, dev, band * abs(size[j]))
    return out


# -------------------------------------------------------------------------------------- torque metrics


def effort(t, tau) -> np.ndarray:
    """Control effort per joint (N²·m²·s): ``∫ τ_j(t)² dt`` over the run, trapezoidal rule."""
    t = _as_time(t)
    tau = _as_signal(tau, "tau", t.size)
    return _trapezoid(tau**2, t, axis=0)


def chattering_rate(t, tau) -> np.ndarray:
    """Chattering index per joint (N·m/s), the one reports use by default: the mean rate of torque change.

    ``CR_j = Σ_k |τ[k+1, j] − τ[k, j]| / (t[-1] − t[0])`` — the torque's total variation per second, i.e. the
    mean of ``|Δτ|/Δt`` weighted by Δt (the plain mean on a uniform grid). A square wave of amplitude A (±A)
    and frequency f gives 4·A·f, whatever the sampling step. Note that a smooth sine A·sin(2πft) also gives
    4·A·f: the rate measures how fast the torque moves overall; chattering shows up as a large rate at small
    tracking error. ``chattering_hf_fraction`` separates switching from slow motion.
    """
    t = _as_time(t)
    tau = _as_signal(tau, "tau", t.size)
    return np.sum(np.abs(np.diff(tau, axis=0)), axis=0) / float(t[-1] - t[0])


def chattering_hf_fraction(t, tau, cutoff: float = 20.0) -> np.ndarray:
    """Chattering index per joint (dimensionless, in [0, 1]): the fraction of the torque's power above ``cutoff``.

    ``HF_j = Σ_{f > cutoff} P_j(f) / Σ_f P_j(f)``, with ``P_j`` the periodogram of τ_j with its mean removed
    (``scipy.signal.periodogram``, Hann window to limit leakage of slow motion into high frequencies). Default
    cutoff 20 Hz: above an arm's closed-loop bandwidth. White noise gives ≈ 1 − cutoff/(fs/2); a slow sine ≈ 0.
    A constant torque (no power) gives 0. Needs uniform sampling (relative jitter ≤ 1e-3) and
    ``0 ≤ cutoff < fs/2``.
    """
    t = _as_time(t)
    tau = _as_signal(tau, "tau", t.size)
    steps = np.diff(t)
    dt = float(np.mean(steps))
    if np.max(np.abs(steps - dt)) > _UNIFORM_RTOL * dt:
        raise ValueError("chattering_hf_fraction needs uniformly sampled t (the periodogram assumes a fixed step)")
    fs = 1.0 / dt
    cutoff = float(cutoff)
    if not np.isfinite(cutoff) or not 0.0 <= cutoff < fs / 2:
        raise ValueError(f"cutoff must be in [0, fs/2) = [0, {fs / 2:g}) Hz; got {cutoff}")
    freqs, power = _signal.periodogram(tau, fs=fs, window="hann", detrend="constant", axis=0)
    total = power.sum(axis=0)
    high = power[freqs > cutoff].sum(axis=0)
    # "no power": a constant torque leaves only round-off (≈ 1e-16 of its size) once its mean is removed
    has_power = np.std(tau, axis=0) > 1e-12 * np.max(np.abs(tau), axis=0)
    out = np.zeros(tau.shape[1])
    out[has_power] = high[has_power] / total[has_power]
    return out


# --------------------------------------------------------------------------------- observer (DOB) metrics


def _dob_pair(d_hat, d, length: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    d_hat = _as_signal(d_hat, "d_hat", length)
    d = _as_signal_or_constant(d, "d", d_hat.shape[0], d_hat.shape[1])
    return d_hat, d


def dob_rms_error(d_hat, d) -> np.ndarray:
    """Disturbance-observer estimation error per joint (N·m): ``sqrt(mean_k (d̂[k, j] − d[k, j])²)``.

    ``d`` is the true disturbance (T, n), or its constant value (n,).
    """
    d_hat, d = _dob_pair(d_hat, d)
    return np.sqrt(np.mean((d_hat - d) ** 2, axis=0))


def dob_convergence_time(t, d_hat, d, *, tol: float = 0.02, atol: float = 1e-6) -> np.ndarray:
    """Time for a disturbance observer to converge to a constant disturbance, per joint (s).

    The time after which ``|d̂ − d|`` stays within the band ``max(tol·|d[-1]|, atol)`` (default 2% of the
    disturbance; ``atol`` in N·m keeps the band open for a joint with no disturbance), measured from t[0] and
    interpolated to the band crossing; the same rule as ``settling_time``. Conventions: 0 if always inside, the run
    length ``t[-1] − t[0]`` if still outside at the last sample. An estimate ``d·(1 − exp(−t/T))`` gives
    ``T·ln(1/tol)`` (T·ln 50 for 2%). ``d`` is (T, n) or the constant value (n,).
    """
    t = _as_time(t)
    d_hat, d = _dob_pair(d_hat, d, t.size)
    tol = _positive(tol, "tol", "fraction of the disturbance")
    atol = float(atol)
    if not np.isfinite(atol) or atol < 0:
        raise ValueError(f"atol must be a finite number ≥ 0 (N·m); got {atol}")
    bands = np.maximum(tol * np.abs(d[-1]), atol)
    return np.array([last_exit_time(t, d_hat[:, j] - d[:, j], bands[j]) for j in range(d.shape[1])])


# --------------------------------------------------------------------------------------------- summary


@dataclasses.dataclass(frozen=True)
class MetricInfo:
    """What a key of ``summarize``'s dict means: its unit, whether it is per joint, and its formula."""

    unit: str
    per_joint: bool
    formula: str


METRICS: dict[str, MetricInfo] = {
    "rms": MetricInfo("rad", True, "sqrt(mean_k e²)"),
    "rms_overall": MetricInfo("rad", False, "sqrt(mean_{k,j} e²)"),
    "rms_tracking": MetricInfo("rad", False, "sqrt(mean_{k,j} e²) over t − t0 ≥ 1 s (after the transient)"),
    "max_abs": MetricInfo("rad", True, "max_k |e|"),
    "steady_state": MetricInfo("rad", True, "mean of e over the last window (default last 10% of the run)"),
    "itae": MetricInfo("rad·s²", True, "∫ (t − t0)|e| dt"),
    "effort": MetricInfo("N²·m²·s", True, "∫ τ² dt (trapezoidal)"),
    "chattering_rate": MetricInfo("N·m/s", True, "Σ|Δτ| / (t[-1] − t[0]); the default chattering index"),
    "chattering_hf_fraction": MetricInfo("1", True, "periodogram power above cutoff / total power (mean removed)"),
    "overshoot": MetricInfo("%", True, "100·max(0, max sign(Δ)(q − r))/|Δ|, Δ = r − q[0], r = q_ref[-1]"),
    "rise_time": MetricInfo("s", True, "t(90% of the move) − t(10% of the move)"),
    "settling_time": MetricInfo("s", True, "last exit from the ±2%·|Δ| band around r, from t[0]"),
    "dob_rms": MetricInfo("N·m", True, "sqrt(mean_k (d̂ − d)²)"),
    "dob_convergence_time": MetricInfo("s", True, "last exit from the ±2%·|d| band, from t[0]"),
}

#: The unit of each key of ``summarize``'s dict.
UNITS: dict[str, str] = {name: info.unit for name, info in METRICS.items()}


def summarize(
    t, e, tau, q_ref=None, *, d_hat=None, d=None, window: float | None = None, band: float = 0.02,
    cutoff: float = 20.0, dob_tol: float = 0.02, min_move: float = MIN_MOVE,
) -> dict[str, np.ndarray | float]:
    """All metrics of one run, as a dict keyed like ``METRICS`` (units in ``UNITS``).

    Always: rms, rms_overall, max_abs, steady_state (``window``), itae, effort, chattering_rate,
    chattering_hf_fraction (``cutoff``); rms_tracking for a run that lasts :data:`TRACKING_WINDOW_START` or more.
    With ``q_ref`` — a step or point-to-point reference, (T, n) or a constant (n,); q = q_ref − e — also
    overshoot, rise_time and settling_time (``band``, ``min_move``): pass it only for such responses, those
    metrics mean nothing on a tracking run. With both ``d_hat`` and ``d``: dob_rms and dob_convergence_time
    (``dob_tol``; meaningful for a constant disturbance). Per-joint values are arrays of shape (n,).
    """
    t = _as_time(t)
    e = _as_signal(e, "e", t.size)
    n = e.shape[1]
    tau = _as_signal(tau, "tau", t.size, n)
    out: dict[str, np.ndarray | float] = {
        "rms": rms_error(e),
        "rms_overall": rms_error_overall(e),
        "max_abs": max_abs_error(e),
        "steady_state": steady_state_error(t, e, window),
        "itae": itae(t, e),
        "effort": effort(t, tau),
        "chattering_rate": chattering_rate(t, tau),
        "chattering_hf_fraction": chattering_hf_fraction(t, tau, cutoff),
    }
    if t[-1] - t[0] >= TRACKING_WINDOW_START:
        out["rms_tracking"] = rms_error_after(t, e)
    if q_ref is not None:
        q_ref = _as_signal_or_constant(q_ref, "q_ref", t.size, n)
        q = q_ref - e
        out["overshoot"] = overshoot(q, q_ref, min_move=min_move)
        out["rise_time"] = rise_time(t, q, q_ref, min_move=min_move)
        out["settling_time"] = settling_time(t, q, q_ref, band=band, min_move=min_move)
    if (d_hat is None) != (d is None):
        raise ValueError("pass both d_hat and d (the observer's estimate and the true disturbance), or neither")
    if d_hat is not None:
        d_hat_arr, d_arr = _dob_pair(d_hat, d, t.size)
        if d_hat_arr.shape[1] != n:
            raise ValueError(f"d_hat has {d_hat_arr.shape[1]} joints but e has {n}")
        out["dob_rms"] = dob_rms_error(d_hat_arr, d_arr)
        out["dob_convergence_time"] = dob_convergence_time(t, d_hat_arr, d_arr, tol=dob_tol)
    return out
