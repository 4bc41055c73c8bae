"""armbench.core.metrics against analytic cases, their documented conventions and input checks.

Tolerances come from the sampling step dt: a crossing time interpolated linearly on a smooth curve y is off by at
most ≈ dt²·|y''|/(8|y'|); a sampled maximum misses the true peak by at most ½·|y''|·(dt/2)²; a sample mean
over a closed grid of N steps differs from the time average by O(1/N).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from armbench.core import metrics as m

DT = 1e-3


def _grid(duration: float, dt: float = DT) -> np.ndarray:
    return np.arange(int(round(duration / dt)) + 1) * dt


def _first_order(t, time_constant):
    return 1.0 - np.exp(-t / time_constant)


def _second_order(t, zeta, wn):
    wd = wn * math.sqrt(1 - zeta**2)
    return 1.0 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))


# ------------------------------------------------------------------------------------------------ errors


def test_rms_of_a_sine_is_amplitude_over_root_two():
    t = _grid(2.0)  # two whole periods of 1 Hz, N = 2000 steps, both end points sampled
    amplitudes = np.array([0.3, 1.0, 2.5])
    e = np.sin(2 * np.pi * t)[:, None] * amplitudes
    rms = m.rms_error(e)
    # closed grid: Σ sin² = N/2 over N + 1 samples, so rms = A/√2·√(N/(N+1)), relative error ≈ 1/(2N) = 2.5e-4
    np.testing.assert_allclose(rms, amplitudes / math.sqrt(2), rtol=1 / (2 * 2000) + 1e-9)
    assert m.rms_error_overall(e) == pytest.approx(math.sqrt(np.mean(rms**2)), rel=1e-12)
    # the grid hits the peaks exactly (t = 0.25 s, 0.75 s)
    np.testing.assert_allclose(m.max_abs_error(e), amplitudes, rtol=1e-12)
    np.testing.assert_allclose(m.max_abs_error(-e), amplitudes, rtol=1e-12)


def test_one_dimensional_signal_is_one_joint():
    t = _grid(1.0)
    e = np.sin(2 * np.pi * t)
    assert m.rms_error(e).shape == (1,)
    assert m.steady_state_error(t, e).shape == (1,)
    assert m.effort(t, e).shape == (1,)


def test_steady_state_error_is_the_signed_mean_over_the_window():
    t = _grid(1.0)
    e = np.stack([t, -2 * t], axis=1)
    # default: last 10% = samples 0.900 … 1.000 (101 samples, boundary included), mean of a ramp = midpoint
    np.testing.assert_allclose(m.steady_state_error(t, e), [0.95, -1.9], rtol=1e-12)
    np.testing.assert_allclose(m.steady_state_error(t, e, window=0.5), [0.75, -1.5], rtol=1e-12)
    np.testing.assert_allclose(m.steady_state_error(t, e, window=10.0), [0.5, -1.0], rtol=1e-12)  # whole run
    # a tiny window keeps the last sample
    np.testing.assert_allclose(m.steady_state_error(t, e, window=1e-9), [1.0, -2.0], rtol=1e-12)
    # time offset does not matter
    np.testing.assert_allclose(m.steady_state_error(t + 7.0, e), [0.95, -1.9], rtol=1e-12)


def test_itae_of_a_constant_error():
    t = _grid(2.0)
    e = np.full((t.size, 2), [0.1, -0.3])
    # ∫₀ᴰ t·|c| dt = |c|·D²/2; the trapezoid rule is exact on the linear integrand
    np.testing.assert_allclose(m.itae(t, e), [0.1 * 2.0, 0.3 * 2.0], rtol=1e-12)


# ---------------------------------------------------------------------------------------- step responses


@pytest.mark.parametrize("time_constant", [0.05, 0.2])
def test_first_order_step_rise_settling_and_no_overshoot(time_constant):
    t = _grid(15 * time_constant)
    starts = np.array([0.0, 0.5, -1.0])
    moves = np.array([1.0, -0.3, 2.0])  # a negative move is measured in its own direction
    q = starts + _first_order(t, time_constant)[:, None] * moves
    q_ref = np.broadcast_to(starts + moves, q.shape)
    # linear interpolation of a crossing: error ≲ dt²/(8·time_constant) (≤ 2.5e-6 s here)
    tol = DT**2 / (8 * time_constant) * 4
    np.testing.assert_allclose(m.rise_time(t, q, q_ref), time_constant * math.log(9), atol=tol)
    np.testing.assert_allclose(m.settling_time(t, q, q_ref), time_constant * math.log(50), atol=tol)
    np.testing.assert_allclose(m.settling_time(t, q, q_ref, band=0.05), time_constant * math.log(20), atol=tol)
    np.testing.assert_array_equal(m.overshoot(q, q_ref), 0.0)
    # the final reference alone (n,) is accepted too
    np.testing.assert_allclose(m.rise_time(t, q, starts + moves), time_constant * math.log(9), atol=tol)


@pytest.mark.parametrize("zeta", [0.1, 0.3, 0.5, 0.7])
def test_second_order_overshoot(zeta):
    wn = 10.0
    t = _grid(5.0)
    moves = np.array([1.0, -0.4])
    q = _second_order(t, zeta, wn)[:, None] * moves
    expected = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    # sampled peak: off by ≤ ½·|y''|·(dt/2)² with |y''| ≤ wn²/√(1−ζ²); in % of the move
    tol = 100 * 0.5 * wn**2 / math.sqrt(1 - zeta**2) * (DT / 2) ** 2 + 1e-9
    np.testing.assert_allclose(m.overshoot(q, moves), expected, atol=tol)


def test_settling_time_is_the_last_exit_from_the_band():
    t = _grid(1.0)
    q = np.ones_like(t)
    q[:101] = np.linspace(0.0, 1.0, 101)  # ramp to the target by t = 0.1 s
    q[700:750] = 1.1  # a late excursion outside the 2% band, t = 0.700 … 0.749 s
    # last outside sample k = 749 (dev 0.1), next sample dev 0: the crossing of 0.02 is at 0.8 of the step
    assert m.settling_time(t, q, 1.0)[0] == pytest.approx(0.749 + 0.8 * DT, abs=1e-12)
    assert m.overshoot(q, 1.0)[0] == pytest.approx(10.0)
    # a symmetric excursion below the target is seen the same way
    q2 = q.copy()
    q2[700:750] = 0.9
    assert m.settling_time(t, q2, 1.0)[0] == pytest.approx(0.749 + 0.8 * DT, abs=1e-12)
    assert m.overshoot(q2, 1.0)[0] == 0.0
    # time offset: measured from t[0]
    assert m.settling_time(t + 3.0, q, 1.0)[0] == pytest.approx(0.749 + 0.8 * DT, abs=1e-9)


def test_response_that_never_rises_or_settles_gets_the_run_length():
    t = _grid(2.0)
    q = 0.85 * _first_order(t, 0.1)  # stops 15% short of the reference
    assert m.rise_time(t, q, 1.0)[0] == pytest.approx(2.0)
    assert m.settling_time(t, q, 1.0)[0] == pytest.approx(2.0)
    assert m.overshoot(q, 1.0)[0] == 0.0
    # still oscillating outside the band at the end
    q_osc = 1.0 + 0.1 * np.sin(2 * np.pi * 3 * t + 0.3)
    q_osc[0] = 0.0
    assert m.settling_time(t, q_osc, 1.0)[0] == pytest.approx(2.0)


def test_a_joint_that_does_not_move_gets_zeros_and_no_nan():
    t = _grid(1.0)
    rng = np.random.default_rng(0)
    q = np.column_stack([_first_order(t, 0.1), 0.3 + 1e-3 * rng.standard_normal(t.size)])
    q[0, 1] = 0.3
    q_ref = np.array([1.0, 0.3 + 1e-8])  # joint 2: a move of 1e-8 rad < MIN_MOVE
    for value in (m.overshoot(q, q_ref), m.rise_time(t, q, q_ref), m.settling_time(t, q, q_ref)):
        assert np.all(np.isfinite(value))
        assert value[1] == 0.0
        assert value[0] >= 0.0
    # above the threshold the joint is measured
    assert m.overshoot(q, np.array([1.0, 0.3 + 1e-3]))[1] > 0.0


def test_rise_time_levels_are_configurable():
    t = _grid(2.0)
    q = _first_order(t, 0.1)
    # 5 %–95 %: T·ln(0.95/0.05) = T·ln 19
    assert m.rise_time(t, q, 1.0, low=0.05, high=0.95)[0] == pytest.approx(0.1 * math.log(19), abs=1e-5)
    with pytest.raises(ValueError, match="low < high"):
        m.rise_time(t, q, 1.0, low=0.9, high=0.1)


# ----------------------------------------------------------------------------------------------- torques


def test_effort_of_a_constant_and_of_a_sine():
    t = _grid(3.0)
    tau = np.full((t.size, 2), [2.0, -5.0])
    np.testing.assert_allclose(m.effort(t, tau), [4.0 * 3.0, 25.0 * 3.0], rtol=1e-12)
    # trapezoid rule over whole periods of a sine is exact: A²·D/2
    sine = 4.0 * np.sin(2 * np.pi * 2.0 * t)
    assert m.effort(t, sine)[0] == pytest.approx(16.0 * 3.0 / 2, rel=1e-10)


@pytest.mark.parametrize("dt", [1e-3, 2.5e-4])
def test_chattering_rate_of_a_square_wave(dt):
    amplitude, frequency, duration = 2.0, 5.0, 1.0
    t = _grid(duration, dt)
    per_half = int(round(1 / (2 * frequency) / dt))
    square = amplitude * np.where((np.arange(t.size) // per_half) % 2 == 0, 1.0, -1.0)
    # 2·f·D = 10 jumps of 2A in D = 1 s: Σ|Δτ|/D = 4·A·f = 40 N·m/s, whatever dt
    assert m.chattering_rate(t, square)[0] == pytest.approx(4 * amplitude * frequency, rel=1e-12)
    assert m.chattering_rate(t, np.full(t.size, 3.0))[0] == 0.0
    # a smooth sine of the same amplitude and frequency has the same total variation per second
    sine = amplitude * np.sin(2 * np.pi * frequency * t)
    assert m.chattering_rate(t, sine)[0] == pytest.approx(4 * amplitude * frequency, rel=1e-4)


def test_hf_fraction_white_noise_versus_slow_sine():
    rng = np.random.default_rng(0)
    t = _grid(10.0)  # fs = 1 kHz, 10 001 samples
    noise = rng.standard_normal((t.size, 8))
    # white noise: the power is spread evenly up to fs/2 = 500 Hz, so the fraction above fc is 1 − fc/500.
    # The estimate is unbiased with a spread (measured over 400 draws) of 0.004 at 20 Hz and 0.009 at 250 Hz:
    # each column within 5σ, the mean of the 8 columns within 5σ/√8.
    assert np.all(m.chattering_hf_fraction(t, noise, cutoff=0.0) > 0.999)
    at_20, at_250 = m.chattering_hf_fraction(t, noise, cutoff=20.0), m.chattering_hf_fraction(t, noise, cutoff=250.0)
    np.testing.assert_allclose(at_20, 1 - 20 / 500, atol=0.02)
    assert at_20.mean() == pytest.approx(1 - 20 / 500, abs=0.007)
    np.testing.assert_allclose(at_250, 0.5, atol=0.045)
    assert at_250.mean() == pytest.approx(0.5, abs=0.016)
    slow = 10.0 + 3.0 * np.sin(2 * np.pi * 0.7 * t)  # a slow move with an offset
    assert m.chattering_hf_fraction(t, slow)[0] < 1e-6
    fast = 3.0 * np.sin(2 * np.pi * 100.0 * t)
    assert m.chattering_hf_fraction(t, fast)[0] > 0.999
    # slow move plus a small fast chatter: about the chatter's share of the power
    mixed = 3.0 * np.sin(2 * np.pi * 0.7 * t) + 0.3 * np.sin(2 * np.pi * 100.0 * t)
    assert m.chattering_hf_fraction(t, mixed)[0] == pytest.approx(0.09 / (9 + 0.09), rel=0.01)
    # a constant torque has no power: 0, not NaN
    assert m.chattering_hf_fraction(t, np.full(t.size, 7.0))[0] == 0.0
    assert m.chattering_hf_fraction(t, np.zeros(t.size))[0] == 0.0


def test_hf_fraction_checks_sampling_and_cutoff():
    t = _grid(1.0)
    tau = np.sin(2 * np.pi * 50 * t)
    with pytest.raises(ValueError, match="cutoff"):
        m.chattering_hf_fraction(t, tau, cutoff=500.0)  # Nyquist
    with pytest.raises(ValueError, match="cutoff"):
        m.chattering_hf_fraction(t, tau, cutoff=-1.0)
    t_bad = t.copy()
    t_bad[500:] += 0.5 * DT
    with pytest.raises(ValueError, match="uniformly"):
        m.chattering_hf_fraction(t_bad, tau)


# ---------------------------------------------------------------------------------------------- observer


def test_dob_convergence_time_of_an_exponential():
    t = _grid(3.0)
    d = np.array([3.0, -1.5])
    time_constants = np.array([0.1, 0.25])
    d_hat = d * (1 - np.exp(-t[:, None] / time_constants))
    tol = DT**2 / (8 * time_constants.min()) * 4
    np.testing.assert_allclose(m.dob_convergence_time(t, d_hat, d), time_constants * math.log(50), atol=tol)
    np.testing.assert_allclose(
        m.dob_convergence_time(t, d_hat, d, tol=0.05), time_constants * math.log(20), atol=tol
    )
    # d as a full (T, n) signal gives the same
    np.testing.assert_allclose(
        m.dob_convergence_time(t, d_hat, np.broadcast_to(d, d_hat.shape)), time_constants * math.log(50), atol=tol
    )
    # the seed-002 acceptance case: 3 N·m within 2% in under 1 s
    assert m.dob_convergence_time(t, d_hat, d)[0] < 1.0


def test_dob_convergence_conventions_and_rms():
    t = _grid(1.0)
    d = np.array([3.0, 0.0])
    never = np.column_stack([np.full(t.size, 2.0), np.zeros(t.size)])  # joint 1 stays 1 N·m off
    np.testing.assert_allclose(m.dob_convergence_time(t, never, d), [1.0, 0.0])
    # RMS estimation error of d̂ = d + 0.5·sin over whole periods: 0.5/√2 (closed grid, N = 1000)
    d_hat = d + 0.5 * np.sin(2 * np.pi * 4 * t)[:, None]
    np.testing.assert_allclose(m.dob_rms_error(d_hat, d), 0.5 / math.sqrt(2), rtol=1e-3)
    with pytest.raises(ValueError, match="tol"):
        m.dob_convergence_time(t, d_hat, d, tol=0.0)


# ----------------------------------------------------------------------------------------------- summary


def test_summarize_bundles_the_metrics_with_units():
    t = _grid(2.0)
    moves = np.array([1.0, -0.5, 0.2])
    q = _first_order(t, 0.1)[:, None] * moves
    q_ref = np.broadcast_to(moves, q.shape)
    e = q_ref - q
    tau = 5.0 * e + 0.1 * np.sin(2 * np.pi * 60 * t)[:, None]
    base = m.summarize(t, e, tau)
    assert set(base) == {"rms", "rms_overall", "rms_tracking", "max_abs", "steady_state", "itae", "effort",
                         "chattering_rate", "chattering_hf_fraction"}
    late = t >= m.TRACKING_WINDOW_START
    assert base["rms_tracking"] == pytest.approx(float(np.sqrt(np.mean(e[late] ** 2))), rel=1e-12)
    assert base["rms_tracking"] < 1e-3 * base["rms_overall"]  # the first-order response has settled after 1 s
    assert "rms_tracking" not in m.summarize(t[t < 0.5], e[t < 0.5], tau[t < 0.5])  # too short for the window
    with pytest.raises(ValueError, match="no sample at or after"):
        m.rms_error_after(t, e, start=3.0)
    full = m.summarize(t, e, tau, q_ref, d_hat=np.full(q.shape, 2.01), d=np.full(3, 2.0))  # within 2% of 2 N·m
    assert set(full) <= set(m.UNITS) and set(m.UNITS) == set(m.METRICS) == set(full)
    for name, value in full.items():
        info = m.METRICS[name]
        if info.per_joint:
            assert np.shape(value) == (3,), name
        else:
            assert isinstance(value, float), name
        assert np.all(np.isfinite(value)), name
    np.testing.assert_allclose(full["rms"], m.rms_error(e))
    np.testing.assert_allclose(full["rise_time"], 0.1 * math.log(9), atol=1e-5)
    np.testing.assert_allclose(full["settling_time"], 0.1 * math.log(50), atol=1e-5)
    np.testing.assert_allclose(full["overshoot"], 0.0)
    np.testing.assert_allclose(full["chattering_rate"], m.chattering_rate(t, tau))
    np.testing.assert_allclose(full["dob_rms"], 0.01)
    np.testing.assert_allclose(full["dob_convergence_time"], 0.0)
    # a constant (n,) reference is accepted in summarize
    np.testing.assert_allclose(m.summarize(t, e, tau, moves)["rise_time"], full["rise_time"])
    assert m.UNITS["chattering_rate"] == "N·m/s" and m.UNITS["effort"] == "N²·m²·s" and m.UNITS["overshoot"] == "%"
    with pytest.raises(ValueError, match="both d_hat and d"):
        m.summarize(t, e, tau, d_hat=tau)


# ---------------------------------------------------------------------------------------------- checks


@pytest.mark.parametrize(
    ("t", "e", "match"),
    [
        (np.zeros((3, 2)), np.zeros((3, 1)), "1-D"),
        (np.array([0.0]), np.zeros((1, 1)), "at least 2"),
        (np.array([0.0, 1.0, 1.0]), np.zeros((3, 1)), "strictly increasing"),
        (np.array([0.0, np.nan, 2.0]), np.zeros((3, 1)), "t must be finite"),
        (np.arange(3.0), np.zeros((4, 1)), "4 samples but t has 3"),
        (np.arange(3.0), np.array([[0.0], [np.inf], [0.0]]), "e must be finite"),
        (np.arange(3.0), np.zeros((3, 2, 2)), r"shape \(T,\) or \(T, n\)"),
    ],
)
def test_bad_inputs_raise_value_errors_that_say_what(t, e, match):
    with pytest.raises(ValueError, match=match):
        m.steady_state_error(t, e)


def test_shape_mismatches_between_signals():
    t = _grid(0.1)
    e = np.zeros((t.size, 3))
    with pytest.raises(ValueError, match="tau has 2 joints"):
        m.summarize(t, e, np.zeros((t.size, 2)))
    with pytest.raises(ValueError, match="tau has"):
        m.summarize(t, e, np.zeros((t.size + 1, 3)))
    with pytest.raises(ValueError, match="q_ref"):
        m.summarize(t, e, e, q_ref=np.zeros((t.size, 2)))
    with pytest.raises(ValueError, match="d has"):
        m.dob_rms_error(np.zeros((5, 2)), np.zeros((5, 3)))
    with pytest.raises(ValueError, match="window"):
        m.steady_state_error(t, e, window=-1.0)
    with pytest.raises(ValueError, match="band"):
        m.settling_time(t, e, np.ones(3), band=0.0)
    with pytest.raises(ValueError, match="min_move"):
        m.overshoot(e, np.ones(3), min_move=0.0)
    with pytest.raises(ValueError, match="numeric"):
        m.rms_error([["a", "b"]])
