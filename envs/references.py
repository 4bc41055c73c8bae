"""Reference trajectories: callables ``t -> (q_d, qd_d, qdd_d)`` (rad, rad/s, rad/s²), each of shape (n,).

- :func:`step`: the seeds 001/003 step from home to a final position (at ``t_step``);
- :func:`ramp`: the seeds 001/003 ramp, a constant-speed move from home to the final position, then held;
- :func:`sine`: ``q_d = offset + amplitude·sin(ω t)``; seed 002 uses θd = sin(πt) on every joint;
- :func:`quintic`: minimum-jerk point-to-point move, at rest at both ends;
- :func:`waypoints`: a clamped cubic spline through ``(t_i, q_i)`` points (at rest at the first and last);
- :func:`make_reference`: one of the above by name, a list of waypoints, or a user callable (validated).

:func:`sine` and :func:`quintic` are affine in fixed vectors: their ``affine`` attribute ``(base, d_q, d_qd, d_qdd,
coefficients)`` gives ``q_d = base + p·d_q``, ``qd_d = v·d_qd``, ``qdd_d = w·d_qdd`` with ``(p, v, w) =
coefficients(t)`` (scalars), the very operations of the call, which the env evaluates in one compiled call.

Every reference built here can be sampled on a whole time grid at once (:func:`sample`; the built-in ones are
vectorised, a user callable is called at each time), which :func:`check_within_limits` uses to check a reference
against the joint position and speed limits over an episode. Bad arguments raise ``ValueError`` naming the
argument and what was expected.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

Reference = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]
#: a reference sampled on a time grid: (q_d, qd_d, qdd_d), each of shape (T, n)
Samples = tuple[np.ndarray, np.ndarray, np.ndarray]

REFERENCE_NAMES = ("step", "ramp", "sine", "quintic")
#: slack of the limit check (rad, rad/s): a reference exactly at a limit passes
LIMIT_TOLERANCE = 1e-9


#: what an array of each non-real numpy dtype kind holds (for error messages)
KIND_NAMES = {"b": "booleans", "c": "complex numbers", "U": "strings", "S": "bytes", "O": "objects",
              "M": "dates", "m": "time deltas", "V": "raw bytes"}


def show(value: Any, width: int = 80) -> str:
    """``repr(value)`` on one line, cut to ``width`` characters (for error messages)."""
    text = " ".join(repr(value).split())
    return text if len(text) <= width else text[: width - 3] + "..."


def real_number(what: str, value: Any) -> float:
    """``value`` as a float if it is a finite real number (not a bool, string or complex), else ``ValueError``
    naming ``what``."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise ValueError(f"{what} must be a finite real number, got {show(value)}")
    return float(value)


def real_vector(what: str, value: Any, n: int | None = None, unit: str = "") -> np.ndarray:
    """``value`` as a float64 vector (a copy) if it is ``n`` finite real numbers (any length ≥ 1 when ``n`` is
    ``None``), else ``ValueError`` naming ``what``."""
    expected = f"{n if n is not None else 'a list of'} finite real numbers" + (f" ({unit})" if unit else "")
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be {expected}, got {show(value)}") from None
    if raw.dtype.kind not in "iuf" or raw.ndim != 1 or raw.size == 0 or (n is not None and raw.shape != (n,)):
        got = f"shape {raw.shape}" if raw.dtype.kind in "iuf" else KIND_NAMES.get(raw.dtype.kind, "non-numbers")
        raise ValueError(f"{what} must be {expected}, got {got}: {show(value)}")
    out = np.array(raw, dtype=np.float64)
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{what} must be {expected}, got non-finite values: {out.tolist()}")
    return out


def _per_joint(what: str, value: Any, n: int) -> np.ndarray:
    """A scalar or ``n`` values (rad) as an ``(n,)`` array."""
    try:
        scalar = np.ndim(value) == 0
    except ValueError:  # a ragged list
        scalar = False
    v = real_vector(what, [value] if scalar else value, unit="rad")
    if v.size not in (1, n):
        raise ValueError(f"{what} must be one value or {n} per-joint values (rad), got {v.size}: {v.tolist()}")
    return np.broadcast_to(v, (n,)).copy()


def _pair(q_start, q_end) -> tuple[np.ndarray, np.ndarray]:
    q0 = real_vector("the reference's start position", q_start, unit="rad")
    q1 = real_vector("the reference's final position", q_end, q0.size, unit="rad")
    return q0, q1


def _duration(what: str, duration: Any) -> float:
    try:
        d = real_number(what, duration)
    except ValueError:
        d = math.nan
    if not d > 0:
        raise ValueError(f"{what} must be a finite real number > 0 (s), got {show(duration)}")
    return d


def step(q_home: np.ndarray, q_final: np.ndarray, t_step: float = 0.0) -> Reference:
    """Step from ``q_home`` to ``q_final`` at ``t_step`` s (zero desired speed and acceleration)."""
    q0, q1 = _pair(q_home, q_final)
    zero = np.zeros_like(q0)

    def reference(t: float):
        return (q1.copy() if t >= t_step else q0.copy()), zero.copy(), zero.copy()

    def batch(t: np.ndarray) -> Samples:
        zeros = np.zeros((t.size, q0.size))
        return np.where((t >= t_step)[:, None], q1, q0), zeros, zeros.copy()

    reference.batch = batch
    return reference


def ramp(q_home: np.ndarray, q_final: np.ndarray, duration: float) -> Reference:
    """Constant-speed move from ``q_home`` to ``q_final`` in ``duration`` s, then held."""
    q0, q1 = _pair(q_home, q_final)
    _duration("the ramp's duration", duration)
    speed = (q1 - q0) / duration
    zero = np.zeros_like(q0)

    def reference(t: float):
        if t < duration:
            return q0 + speed * max(t, 0.0), speed.copy() if t >= 0 else zero.copy(), zero.copy()
        return q1.copy(), zero.copy(), zero.copy()

    def batch(t: np.ndarray) -> Samples:
        moving = (t < duration)[:, None]
        q = np.where(moving, q0 + speed * np.maximum(t, 0.0)[:, None], q1)
        qd = np.where(moving & (t >= 0)[:, None], speed, 0.0)
        return q, qd, np.zeros_like(q)

    reference.batch = batch
    return reference


def sine(n_dof: int, amplitude: float | np.ndarray = 1.0, omega: float = np.pi,
         offset: float | np.ndarray = 0.0) -> Reference:
    """``q_d = offset + amplitude·sin(ω t)`` on every joint (seed 002: amplitude 1 rad, ω = π rad/s)."""
    a = _per_joint("the sine's amplitude", amplitude, n_dof)
    o = _per_joint("the sine's offset", offset, n_dof)
    real_number("the sine's omega (rad/s)", omega)

    # (a·ω)·c and ((−a)·ω²)·s: how ``a * omega * c`` and ``-a * omega**2 * s`` evaluate, left to right
    d_qd, d_qdd = a * omega, -a * omega**2

    def coefficients(t: float):
        s = np.sin(omega * t)
        return s, np.cos(omega * t), s

    def reference(t: float):
        s, c, _ = coefficients(t)
        return o + a * s, d_qd * c, d_qdd * s

    def batch(t: np.ndarray) -> Samples:
        s, c = np.sin(omega * t)[:, None], np.cos(omega * t)[:, None]
        return o + a * s, d_qd * c, d_qdd * s

    reference.affine = (o, a, d_qd, d_qdd, coefficients)
    reference.batch = batch
    return reference


def quintic(q_start: np.ndarray, q_end: np.ndarray, duration: float) -> Reference:
    """Minimum-jerk (quintic) move from ``q_start`` to ``q_end`` in ``duration`` s, at rest at both ends, then
    held at ``q_end``."""
    q0, q1 = _pair(q_start, q_end)
    dq = q1 - q0
    _duration("the quintic's duration", duration)

    def coefficients(t: float) -> tuple[float, float, float]:
        if t >= duration:
            return 1.0, 0.0, 0.0  # the held phase: the formula at s = 1
        s = min(max(t / duration, 0.0), 1.0)
        pos = 10 * s**3 - 15 * s**4 + 6 * s**5
        moving = 0 < t < duration
        vel = (30 * s**2 - 60 * s**3 + 30 * s**4) / duration if moving else 0.0
        acc = (60 * s - 180 * s**2 + 120 * s**3) / duration**2 if moving else 0.0
        return pos, vel, acc

    def reference(t: float):
        pos, vel, acc = coefficients(t)
        return q0 + pos * dq, vel * dq, acc * dq

    def batch(t: np.ndarray) -> Samples:
        s = np.clip(t / duration, 0.0, 1.0)
        moving = (0 < t) & (t < duration)
        pos = 10 * s**3 - 15 * s**4 + 6 * s**5
        vel = np.where(moving, (30 * s**2 - 60 * s**3 + 30 * s**4) / duration, 0.0)
        acc = np.where(moving, (60 * s - 180 * s**2 + 120 * s**3) / duration**2, 0.0)
        return q0 + pos[:, None] * dq, vel[:, None] * dq, acc[:, None] * dq

    reference.affine = (q0, dq, dq, dq, coefficients)
    reference.batch = batch
    return reference


def waypoints(times: Sequence[float], positions: Sequence[Sequence[float]]) -> Reference:
    """Clamped cubic spline through ``positions[i]`` at ``times[i]`` (s), at rest at both ends, held after."""
    from scipy.interpolate import CubicSpline

    t = real_vector("the waypoint times", times, unit="s")
    q = np.array([real_vector(f"waypoint {i}'s position", p, unit="rad") for i, p in enumerate(positions)])
    if len(t) < 2 or q.ndim != 2 or q.shape[0] != len(t):
        raise ValueError(f"need ≥ 2 times and one position vector (all of one length) per time; got times {t.shape}, "
                         f"positions {q.shape}")
    if np.any(np.diff(t) <= 0):
        raise ValueError(f"waypoint times must be strictly increasing, got {t.tolist()}")
    spline = CubicSpline(t, q, bc_type="clamped")
    d1, d2 = spline.derivative(1), spline.derivative(2)

    def reference(tt: float):
        tc = min(max(tt, t[0]), t[-1])
        if tt != tc:
            return spline(tc), np.zeros(q.shape[1]), np.zeros(q.shape[1])
        return spline(tc), d1(tc), d2(tc)

    def batch(tt: np.ndarray) -> Samples:
        tc = np.clip(tt, t[0], t[-1])
        inside = (tt == tc)[:, None]
        return spline(tc), np.where(inside, d1(tc), 0.0), np.where(inside, d2(tc), 0.0)

    reference.batch = batch
    return reference


def validated(reference: Callable, n_dof: int) -> Reference:
    """Wrap a user callable so a wrong shape or a non-finite value fails with a clear message (``ValueError``
    naming the output and the time). It returns fresh float64 arrays, as every reference of this module does."""

    def checked(t: float):
        out = reference(t)
        if not (isinstance(out, tuple | list) and len(out) == 3):
            raise ValueError(f"a reference must return (q_d, qd_d, qdd_d); got {type(out).__name__} at t={t}")
        try:
            arrays = tuple(np.array(x, dtype=np.float64) for x in out)  # copies: the env may write into them
        except (TypeError, ValueError):
            raise ValueError(f"a reference must return three vectors of {n_dof} real numbers (q_d, qd_d, qdd_d); "
                             f"got {show(out)} at t={t}") from None
        for name, a in zip(("q_d", "qd_d", "qdd_d"), arrays, strict=True):
            if a.shape != (n_dof,):
                raise ValueError(f"reference {name} has shape {a.shape} at t={t}; expected ({n_dof},)")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"reference {name} is not finite at t={t}: {a}")
        return arrays

    def batch(times: np.ndarray) -> Samples:
        # the user callable at every time; checked in bulk, or call by call to name the first bad output
        outs = [reference(float(t)) for t in times]
        try:
            stacked = np.asarray(outs, dtype=np.float64)
            fine = stacked.shape == (len(times), 3, n_dof) and bool(np.all(np.isfinite(stacked)))
        except (TypeError, ValueError):
            fine = False
        if not fine:
            for t in times:
                checked(float(t))
            raise ValueError("a reference must return the same three vectors when called again at a time")
        return stacked[:, 0, :], stacked[:, 1, :], stacked[:, 2, :]

    checked.batch = batch
    return checked


def sample(reference: Reference, times: np.ndarray) -> Samples:
    """``reference`` at every time of ``times`` (s, shape (T,)): (q_d, qd_d, qdd_d), each (T, n). Vectorised for
    the references of this module (their ``batch``), else one call per time."""
    times = np.asarray(times, dtype=np.float64)
    batch = getattr(reference, "batch", None)
    if batch is not None:
        return batch(times)
    rows = [reference(float(t)) for t in times]
    return tuple(np.array([r[i] for r in rows], dtype=np.float64) for i in range(3))  # type: ignore[return-value]


def limit_violations(times: np.ndarray, q: np.ndarray, qd: np.ndarray, low: np.ndarray, high: np.ndarray,
                     speed: np.ndarray, joints: Sequence[int], what: str = "reaches") -> list[str]:
    """One phrase per joint of ``joints`` whose position ``q`` (T, n) leaves [``low``, ``high``] (rad) or whose
    speed ``|qd|`` exceeds ``speed`` (rad/s), with how far, where and when (``times``, s); joints are named
    1-based with their 0-based index."""
    out = []
    tol = LIMIT_TOLERANCE
    for j in joints:
        name = f"joint {j + 1} (index {j})"
        k = int(np.argmin(q[:, j]))
        if q[k, j] < low[j] - tol:
            out.append(f"{name} {what} {q[k, j]:.4g} rad at t = {times[k]:.4g} s, {low[j] - q[k, j]:.4g} rad below "
                       f"its lower limit {low[j]:.4g} rad")
        k = int(np.argmax(q[:, j]))
        if q[k, j] > high[j] + tol:
            out.append(f"{name} {what} {q[k, j]:.4g} rad at t = {times[k]:.4g} s, {q[k, j] - high[j]:.4g} rad above "
                       f"its upper limit {high[j]:.4g} rad")
        k = int(np.argmax(np.abs(qd[:, j])))
        if abs(qd[k, j]) > speed[j] + tol:
            out.append(f"{name} {what} the speed {abs(qd[k, j]):.4g} rad/s at t = {times[k]:.4g} s, "
                       f"{abs(qd[k, j]) - speed[j]:.4g} rad/s above its limit {speed[j]:.4g} rad/s")
    return out


def check_within_limits(reference: Reference, times: np.ndarray, limits: Any, joints: Sequence[int],
                        what: str = "reference", hint: str = "") -> None:
    """``ValueError`` (one line: each joint that leaves its limits, by how much and when) unless ``reference``
    stays within the position limits and below the speed limits of ``limits`` (a
    :class:`~armbench.envs.dynamics.JointLimits`) on ``joints`` at every time of ``times`` (s); ``hint`` ends the
    message."""
    times = np.asarray(times, dtype=np.float64)
    q, qd, _ = sample(reference, times)
    problems = limit_violations(times, q, qd, limits.position_low, limits.position_high, limits.velocity, joints)
    if problems:
        raise ValueError(f"{what} leaves the joint limits: " + "; ".join(problems) + hint)


def make_reference(spec, n_dof: int, q_home: np.ndarray, q_final: np.ndarray | None = None,
                   duration: float = 1.0) -> Reference:
    """Build a reference from a name (``"step"``, ``"ramp"``, ``"sine"``, ``"quintic"``), a list of
    ``(t, q)`` waypoints, or a callable ``t -> (q, qd, qdd)``.

    ``q_home`` is the start; ``q_final`` the end of step/ramp/quintic; ``duration`` the ramp/quintic time (s).
    Every bad argument raises ``ValueError`` naming it.
    """
    if callable(spec):
        return validated(spec, n_dof)
    if isinstance(spec, str):
        if spec == "sine":
            return sine(n_dof)
        if spec not in REFERENCE_NAMES:
            raise ValueError(f"unknown reference {spec!r}; accepted: {list(REFERENCE_NAMES)}, waypoints, a callable")
        if q_final is None:
            raise ValueError(f"reference {spec!r} needs a final position")
        q_home = real_vector("the reference's start position", q_home, n_dof, unit="rad")
        q_final = real_vector(f"the final position of reference {spec!r}", q_final, n_dof, unit="rad")
        if spec == "step":
            return step(q_home, q_final)
        if spec == "ramp":
            return ramp(q_home, q_final, duration)
        return quintic(q_home, q_final, duration)
    if isinstance(spec, Sequence) and not isinstance(spec, (bytes, bytearray)) and len(spec) >= 2:
        times, positions = [], []
        for i, w in enumerate(spec):
            if isinstance(w, (str, bytes)) or not isinstance(w, Sequence) or len(w) != 2:
                raise ValueError(f"waypoint {i} must be a pair (t, q) with t in s and q {n_dof} joint positions in "
                                 f"rad, got {show(w)}")
            times.append(real_number(f"waypoint {i}'s time (s)", w[0]))
            positions.append(real_vector(f"waypoint {i}'s position", w[1], n_dof, unit="rad"))
        return waypoints(times, positions)
    raise ValueError(
        f"reference must be one of {list(REFERENCE_NAMES)}, a list of (t, q) waypoints or a callable; got {show(spec)}"
    )
