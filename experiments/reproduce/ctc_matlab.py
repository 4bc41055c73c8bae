"""The CTC paper ("PUMA-560 Robot Manipulator Position Computed Torque Control Methods Using MATLAB/SIMULINK and
Their Integration into Graduate Nonlinear Control and MATLAB Courses"; docs/references.md): Tables 3–6 and the
overshoot / rise-time figures quoted in Section 4.

What runs: PD-CTC ("ctc-pd", eq 56) and PID-CTC ("ctc-pid") on the PUMA 560 with joints 1–3 active and the wrist
locked at home (``active_joints=(0, 1, 2)``: "the second three axes are locked", Section 2), on the analytic
backend with the seed model (controller model = plant: the paper's Simulink set-up) and on PyBullet (URDF plant,
same seed-model controller). Every gain row of Tables 3–6, step and ramp; the two "optimal" rows of the text
(step PID 70/15/75, PD 30/4) also with the 40% band-limited noise on several seeds.

Choices the paper leaves open (documented in the report):

- final position: "the first, second, and third joints are moved from home to final position" with no value;
  Simulink's Step block defaults to a final value of 1, so the step goes from home (0) to 1 rad on joints 1 and 3
  and to −1 rad on joint 2 (the PUMA's joint 2 upper limit is 0.785 rad: +1 rad would hit it on PyBullet), the
  step of :mod:`armbench.baselines.tuning`'s ``puma-step`` scenario;
- ramp: the same move at constant speed over 3 s, then held (slope 1/3 rad/s). The only time the text gives is
  "after t = 3 sec both of graphs remain unchanged" (Section 4, about Figures 7–8 and Tables 4 and 6);
- run length 5 s (not given); steady-state error = mean error over the last 10% of the run (0.5 s), signed, the
  metrics module's definition; RMS error = RMS over the whole run and joints 1–3;
- noise: σ = 40% × the RMS of the same run's noise-free control torque, per joint (module docstring of
  :mod:`armbench.experiments.reproduce`), on joints 1–3, held 0.1 s (the paper's sample time);
- no torque clipping: the seed model has no drive limits (the peak |τ|/τ_max is reported).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from armbench.core import metrics
from armbench.core.episodes import EpisodeRecord
from armbench.core.files import pyplot, save_figure_atomically
from armbench.core.scenarios import NOISE_LEVEL, NOISE_SAMPLE_TIME
from armbench.experiments.reproduce.common import (
    BACKEND_LABELS,
    PHYSICS_DT,
    Budget,
    Job,
    Options,
    input_rms,
    mean_std,
    noise_spec,
    run_episode,
    unique_jobs,
)
from armbench.experiments.reproduce.report import (
    Comparison,
    Report,
    Table,
    fmt,
    fmt_joints,
    fmt_paper,
    fmt_paper_joints,
    fmt_pm,
)

#: the reproduction's name (``armbench reproduce ctc-matlab``, run folder, report id)
NAME = "ctc-matlab"
#: the paper's title (docs/references.md)
PAPER = ("PUMA-560 Robot Manipulator Position Computed Torque Control Methods Using MATLAB/SIMULINK and Their "
         "Integration into Graduate Nonlinear Control and MATLAB Courses")
ROBOT = "puma560"
#: joints 1–3 active (0-based), the wrist locked at home
ACTIVE = (0, 1, 2)
#: final position of the step and the ramp, rad (see the module docstring)
Q_FINAL = (1.0, -1.0, 1.0, 0.0, 0.0, 0.0)
#: duration of the ramp's move, s
RAMP_SECONDS = 3.0
#: episode length, s
EPISODE_SECONDS = 5.0
#: the paper's names of the controllers
LABELS = {"ctc-pd": "PD-CTC", "ctc-pid": "PID-CTC"}


# ------------------------------------------------------------------------------------ the paper's numbers
@dataclasses.dataclass(frozen=True)
class PaperRow:
    """One gain row of Tables 3–6 (the paper lists the same gains for joints 1, 2 and 3 in every row).

    :param row: the row number printed in the table.
    :param kp: K_p, 1/s². :param kv: K_v, 1/s. :param ki: K_i, 1/s³ (``None`` in the PD tables).
    :param rms: the "RMS error" column (rad, as printed: some are negative).
    :param ss: the "SS error 1/2/3" columns (rad).
    """

    row: int
    kp: float
    kv: float
    ki: float | None
    rms: float
    ss: tuple[float, float, float]


@dataclasses.dataclass(frozen=True)
class PaperTable:
    """One of Tables 3–6: the controller and reference it tunes and its rows."""

    number: int
    controller: str
    reference: str
    caption: str
    rows: tuple[PaperRow, ...]

    @property
    def source(self) -> str:
        return f"CTC paper, Section 4 (Results), Table {self.number}: \"{self.caption}\""


def _r(row: int, kp: float, kv: float, ki: float | None, rms: float, ss: Sequence[float]) -> PaperRow:
    ss3 = tuple(float(s) for s in ss)
    return PaperRow(row, kp, kv, ki, rms, (ss3 * 3)[:3] if len(ss3) == 1 else ss3)  # type: ignore[arg-type]


#: Tables 3–6 as printed (Section 4, after "Tuning parameters of PID-CTC and PD-CTC ... are shown in Tables 3 to 6")
TABLES: tuple[PaperTable, ...] = (
    PaperTable(3, "ctc-pid", "step", "Tuning parameters of a step PID-CTC", (
        _r(1, 70, 24, 70, 2.276e-5, [-3.81e-5]),
        _r(2, 50, 24, 70, 3.34e-5, [-5.6e-5]),
        _r(3, 70, 15, 75, 0.0, [0.0]),
        _r(4, 70, 24, 50, 3.7e-5, [-6.2e-5]),
    )),
    PaperTable(4, "ctc-pid", "ramp", "Tuning parameters of a ramp PID-CTC", (
        _r(1, 90, 10, 25, -1.2e-6, [-1.6e-6]),
        _r(2, 50, 10, 25, -4.5e-9, [-6e-9]),
        _r(3, 90, 3, 25, -8.8e-7, [-1.17e-6]),
        _r(4, 90, 10, 10, -2.4e-5, [-3.2e-5]),
    )),
    PaperTable(5, "ctc-pd", "step", "Tuning parameters of a step PD-CTC", (
        _r(1, 8, 4, None, 2.276e-5, [-3.81e-5]),
        _r(2, 30, 4, None, 1.34e-5, [-3.6e-5, -2.54e-5, -1.6e-5]),
        _r(3, 1, 4, None, 0.0039, [0.0065]),
        _r(4, 8, 40, None, 0.502, [5.043]),
        _r(5, 8, 0.5, None, 0.0026, [0.0043]),
    )),
    PaperTable(6, "ctc-pd", "ramp", "Tuning parameters of a ramp PD-CTC", (
        _r(1, 8, 4, None, 3.2e-5, [-2.81e-5, -2.6e-5, -2.1e-5]),
        _r(2, 30, 4, None, -6e-5, [-8e-5, -8.6e-5, -8.9e-5]),
        _r(3, 1, 4, None, 0.000305, [0.00024]),
        _r(4, 8, 40, None, 0.6, [4.93]),
        _r(5, 8, 0.5, None, 0.5, [2.9]),
    )),
)

#: the "optimal" gains the text names (Section 4, "Trajectory Performance"): step PID-CTC K_p = 70, K_v = 15,
#: K_i = 75 (printed "K_p = 70, K_p = 15, K_i = 75"; Table 3 row 3) and step/ramp PD-CTC K_p = 30, K_v = 4
#: (Tables 5–6 row 2); the ramp PID-CTC's are K_p = 50, K_v = 10, K_i = 25 (Table 4 row 2)
OPTIMAL = {"ctc-pid": (70.0, 15.0, 75.0), "ctc-pd": (30.0, 4.0, None)}

#: the figures quoted in the text of Section 4 for the step with the optimal gains
QUOTES: dict[str, dict[str, Any]] = {
    "noise-free": {
        "source": "CTC paper, Section 4, \"Trajectory Performance\" (the paragraph after Figure 8)",
        "ctc-pid": {"overshoot": 1.32, "rise_time": 0.5, "steady_state": 0.0, "rms": 0.0},
        # printed "Steady State error ≅ −3^{-5}" (read −3e-5) and "RMS error = −1.6×10^{-5}"
        "ctc-pd": {"overshoot": 6.44, "rise_time": 0.403, "steady_state": -3e-5, "rms": -1.6e-5},
    },
    "noise": {
        "source": "CTC paper, Section 4, \"Disturbance Rejection\" and \"Errors in the model\" (Figures 9–12)",
        "ctc-pid": {"overshoot": 1.8, "rise_time": 0.5, "steady_state": -0.0019, "rms": 0.0025},
        "ctc-pd": {"overshoot": 8.0, "rise_time": 0.41, "steady_state": 0.005, "rms": 0.0042},
    },
    # "the steady state and RMS error increased rapidly approximately 130%" (Section 4, last paragraph)
    "increase_percent": 130.0,
}


# ------------------------------------------------------------------------------------------------ runs
def _gains(controller: str, kp: float, kv: float, ki: float | None) -> dict[str, float]:
    return {"kp": kp, "kv": kv} if controller == "ctc-pd" else {"kp": kp, "kv": kv, "ki": float(ki or 0.0)}


def _key(controller: str, gains: tuple[float, float, float | None], reference: str, backend: str,
         noise_seed: int | None = None) -> str:
    kp, kv, ki = gains
    g = f"kp={kp:g},kv={kv:g}" + ("" if ki is None else f",ki={ki:g}")
    return f"{NAME}/{controller}/{g}/{reference}/{backend}/" + ("nominal" if noise_seed is None
                                                                  else f"noise{noise_seed}")


def _episode(controller: str, gains: tuple[float, float, float | None], reference: str, backend: str,
             seconds: float, seed: int = 0, disturbance: Any = None) -> EpisodeRecord:
    from armbench.baselines import make_controller
    from armbench.envs.dynamics import load_model

    ctrl = make_controller(controller, load_model(ROBOT), **_gains(controller, *gains))
    return run_episode(ROBOT, backend, ctrl, episode_seconds=seconds, seed=seed, clip=False, reference=reference,
                       q_final=list(Q_FINAL), move_seconds=RAMP_SECONDS, active_joints=ACTIVE,
                       disturbance=disturbance)


def _nominal_job(controller: str, gains: tuple[float, float, float | None], reference: str, backend: str,
                 seconds: float) -> Job:
    return Job(_key(controller, gains, reference, backend),
               lambda _: _episode(controller, gains, reference, backend, seconds))


def _noise_job(controller: str, gains: tuple[float, float, float | None], backend: str, seconds: float,
               seed: int) -> Job:
    def run(results: dict[str, Any]) -> EpisodeRecord:
        amplitude = input_rms(results[_key(controller, gains, "step", backend)], ACTIVE)
        return _episode(controller, gains, "step", backend, seconds, seed, noise_spec(amplitude, ACTIVE))

    return Job(_key(controller, gains, "step", backend, seed), run)


def plan(budget: Budget, options: Options | None = None) -> list[Job]:
    """Every episode of the reproduction, in an order where each noisy run follows its noise-free twin."""
    seconds = budget.seconds(EPISODE_SECONDS)
    jobs: list[Job] = []
    for table in TABLES:
        for row in budget.rows(table.rows):
            for backend in budget.backends:
                jobs.append(_nominal_job(table.controller, (row.kp, row.kv, row.ki), table.reference, backend,
                                         seconds))
    for controller, gains in OPTIMAL.items():
        for backend in budget.backends:
            jobs.append(_nominal_job(controller, gains, "step", backend, seconds))
            jobs += [_noise_job(controller, gains, backend, seconds, s) for s in budget.seeds]
    return unique_jobs(jobs)


# ------------------------------------------------------------------------------------- linear theory
def linear_response(controller: str, gains: tuple[float, float, float | None], reference: str,
                    t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(q_d, q) of the exact-model closed loop on one joint for a unit move (rad), sampled at ``t`` (s).

    With the exact model, CTC leaves q̈ = q̈_d + K_v (q̇_d − q̇) + K_p e + K_i ∫e on every joint. The env's step has
    q̇_d = q̈_d = 0 and the ramp q̈_d = 0, so Q/Q_d = (K_p s + K_i)/(s³ + K_v s² + K_p s + K_i) for the step and
    (K_v s² + K_p s + K_i)/(…) for the ramp (K_i = 0: the PD loop), simulated with ``scipy.signal.lsim``.
    """
    from scipy import signal

    kp, kv, ki = gains
    ki = float(ki or 0.0) if controller == "ctc-pid" else 0.0
    den = [1.0, kv, kp, ki] if ki > 0 else [1.0, kv, kp]
    if reference == "step":
        num = [kp, ki] if ki > 0 else [kp]
        q_d = np.ones_like(t)
    else:
        num = [kv, kp, ki] if ki > 0 else [kv, kp]
        q_d = np.minimum(t / RAMP_SECONDS, 1.0)
    _, q, _ = signal.lsim(signal.TransferFunction(num, den), q_d, t)
    return q_d, np.asarray(q, dtype=float)


def _theory(controller: str, gains: tuple[float, float, float | None], reference: str,
            seconds: float) -> dict[str, float]:
    t = np.arange(int(round(seconds / PHYSICS_DT))) * PHYSICS_DT
    q_d, q = linear_response(controller, gains, reference, t)
    e = q_d - q
    out = {"rms": float(metrics.rms_error_overall(e)), "steady_state": float(metrics.steady_state_error(t, e)[0])}
    if reference == "step":
        out["overshoot"] = float(metrics.overshoot(q, np.array([1.0]))[0])
        out["rise_time"] = float(metrics.rise_time(t, q, np.array([1.0]))[0])
    return out


# ------------------------------------------------------------------------------------------ our metrics
def _summary(rec: EpisodeRecord, step: bool) -> dict[str, Any]:
    a = list(ACTIVE)
    e = rec.e[:, a]
    out: dict[str, Any] = {"rms": metrics.rms_error_overall(e), "steady_state": metrics.steady_state_error(rec.t, e),
                           "peak_torque_ratio": rec.peak_torque_ratio(a), "diverged": rec.diverged}
    if step:
        final = rec.q_ref[-1, a]
        out["overshoot"] = metrics.overshoot(rec.q[:, a], final)
        out["rise_time"] = metrics.rise_time(rec.t, rec.q[:, a], final)
    return out


def _zeta_for_overshoot(percent: float) -> float:
    """Damping ratio of a second-order loop with this overshoot (%)."""
    x = math.log(percent / 100.0)
    return -x / math.sqrt(math.pi**2 + x**2)


# ---------------------------------------------------------------------------------------------- report
def build_report(results: dict[str, Any], budget: Budget, options: Options | None = None) -> Report:
    """The CTC paper's report from the results of :func:`plan`'s jobs."""
    seconds = budget.seconds(EPISODE_SECONDS)
    backends = list(budget.backends)
    rep = Report(NAME, "PD / PID computed-torque control of the PUMA 560 (Tables 3–6)", PAPER, budget=budget.name)
    rep.setup = [
        "Plant: PUMA 560, joints 1–3 active, joints 4–6 locked at home (`active_joints=(0, 1, 2)`); analytic backend "
        "= the seed model (RK4, 1 ms; the controller's model is the plant: the paper's set-up) and PyBullet (URDF "
        "plant, same seed-model controller). The controller runs at every 1 ms physics step; no torque clipping "
        "(the seed model has no drive limits).",
        f"Step: home (0) → q_final = (1, −1, 1) rad on joints 1–3 at t = 0 (the paper gives no final position; "
        f"Simulink's Step block defaults to 1; joint 2 goes to −1 rad because its upper limit is 0.785 rad). Ramp: "
        f"the same move at constant speed over {RAMP_SECONDS:g} s, then held (the text: \"after t = 3 sec both of "
        f"graphs remain unchanged\"). Run length {seconds:g} s.",
        "RMS error: over the whole run and joints 1–3 (`metrics.rms_error_overall`), rad. SS error: signed mean "
        "of e = q_d − q over the last 10% of the run (`metrics.steady_state_error`), rad, joints 1 / 2 / 3. "
        "Overshoot (%) and 10–90% rise time (s): `metrics.overshoot`, `metrics.rise_time`, mean over joints 1–3.",
        f"40% noise: band-limited white noise (`band-limited-noise`) on joints 1–3, held {NOISE_SAMPLE_TIME:g} s "
        f"(the paper's sample time), σ_j = {NOISE_LEVEL:g} × RMS of joint j's control torque in the same "
        "controller's noise-free run on the same plant, so that \"40% relative to the input signal amplitude\" "
        f"holds literally for the plant's input (the torque); seeds {list(budget.seeds)} (mean ± std over seeds).",
        "Linear theory: with the exact model CTC leaves q̈ = q̈_d + K_v(q̇_d − q̇) + K_p e (+ K_i ∫e) on each joint; "
        "its closed-form response (scipy.signal.lsim, same grid) is the column \"theory\".",
    ]

    # ---- Tables 3–6
    for table in TABLES:
        cols = ["row", "K_p, K_v" + (", K_i" if table.controller == "ctc-pid" else ""), "RMS paper"]
        cols += [f"RMS ours {BACKEND_LABELS[b]}" for b in backends] + ["RMS theory", "SS 1/2/3 paper"]
        cols += [f"SS 1/2/3 ours {BACKEND_LABELS[b]}" for b in backends] + ["SS theory"]
        tab = Table(f"Table {table.number}: {table.reference} {LABELS[table.controller]}", cols, source=table.source)
        peaks = []
        for row in budget.rows(table.rows):
            gains = (row.kp, row.kv, row.ki)
            ours = {b: _summary(results[_key(table.controller, gains, table.reference, b)], table.reference == "step")
                    for b in backends}
            th = _theory(table.controller, gains, table.reference, seconds)
            signs = np.sign(np.array(Q_FINAL)[list(ACTIVE)])
            g = f"{row.kp:g}, {row.kv:g}" + ("" if row.ki is None else f", {row.ki:g}")
            tab.add([row.row, g, fmt_paper(row.rms), *[fmt(ours[b]["rms"]) for b in backends], fmt(th["rms"]),
                     fmt_paper_joints(row.ss), *[fmt_joints(ours[b]["steady_state"]) for b in backends],
                     fmt_joints(th["steady_state"] * signs)])
            peaks += [ours[b]["peak_torque_ratio"] for b in backends]
            for quantity, paper, key in (("RMS error (rad)", row.rms, "rms"),
                                         ("SS error joints 1-3 (rad)", list(row.ss), "steady_state")):
                rep.comparisons.append(Comparison(f"Table {table.number}", f"row {row.row}", quantity, paper,
                                                  {**{b: ours[b][key] for b in backends}, "theory": th[key]},
                                                  table.source))
            if any(ours[b]["diverged"] for b in backends):
                tab.notes.append(f"row {row.row}: diverged on {[b for b in backends if ours[b]['diverged']]}")
        tab.notes.append(f"peak |τ|/τ_max over these runs: {fmt(max(peaks))} (> 1: a real drive would "
                         "saturate; the seed model has no drive limits and none are applied)")
        rep.tables.append(tab)

    # ---- the quoted overshoot / rise time / SS / RMS
    quote = Table("Step response with the text's optimal gains (PID-CTC 70/15/75, PD-CTC 30/4), without and with "
                  "40% noise",
                  ["case", "quantity", "controller", "paper", *[f"ours {BACKEND_LABELS[b]}" for b in backends],
                   "theory (noise-free)"],
                  source=f"{QUOTES['noise-free']['source']}; {QUOTES['noise']['source']}")
    n = len(budget.seeds)
    rms_increase: dict[str, dict[str, float]] = {}
    for case in ("noise-free", "noise"):
        for quantity, label, unit in (("overshoot", "overshoot", "%"), ("rise_time", "rise time 10–90%", "s"),
                                      ("steady_state", "SS error", "rad"), ("rms", "RMS error", "rad")):
            for controller, gains in OPTIMAL.items():
                paper = QUOTES[case][controller][quantity]
                ours_vals: dict[str, Any] = {}
                cells = []
                for b in backends:
                    keys = ([_key(controller, gains, "step", b)] if case == "noise-free"
                            else [_key(controller, gains, "step", b, s) for s in budget.seeds])
                    vals = [_scalar(_summary(results[k], True), quantity) for k in keys]
                    m, s = mean_std(vals)
                    ours_vals[b] = vals
                    cells.append(fmt(m) if case == "noise-free" else fmt_pm(m, s, n))
                th = _theory(controller, gains, "step", seconds)
                th_val = abs(th[quantity]) if quantity == "steady_state" else th[quantity]
                quote.add([case, f"{label} ({unit})", controller, fmt_paper(paper), *cells,
                           fmt(th_val) if case == "noise-free" else "—"])
                rep.comparisons.append(Comparison("quotes", f"{case} {controller}", f"{label} ({unit})", paper,
                                                  {**ours_vals, "theory": th_val}, QUOTES[case]["source"]))
    for controller, gains in OPTIMAL.items():
        for b in backends:
            base = _summary(results[_key(controller, gains, "step", b)], True)["rms"]
            noisy = [_summary(results[_key(controller, gains, "step", b, s)], True)["rms"] for s in budget.seeds]
            rms_increase.setdefault(controller, {})[b] = 100.0 * (float(np.mean(noisy)) - base) / base
        quote.add(["noise vs noise-free", "RMS error increase (%)", controller, fmt_paper(QUOTES["increase_percent"]),
                   *[fmt(rms_increase[controller][b]) for b in backends], "—"])
        rep.comparisons.append(Comparison("quotes", f"increase {controller}", "RMS error increase (%)",
                                          QUOTES["increase_percent"], rms_increase[controller],
                                          "CTC paper, Section 4, last paragraph"))
        ss_increase = {}
        for b in backends:
            base = _scalar(_summary(results[_key(controller, gains, "step", b)], True), "steady_state")
            noisy = [_scalar(_summary(results[_key(controller, gains, "step", b, s)], True), "steady_state")
                     for s in budget.seeds]
            ss_increase[b] = 100.0 * (float(np.mean(noisy)) - base) / base if base > 0 else math.inf
        quote.add(["noise vs noise-free", "SS error increase (%)", controller, fmt_paper(QUOTES["increase_percent"]),
                   *[fmt(ss_increase[b]) for b in backends], "—"])
        rep.comparisons.append(Comparison("quotes", f"increase {controller}", "SS error increase (%)",
                                          QUOTES["increase_percent"], ss_increase,
                                          "CTC paper, Section 4, last paragraph"))
    sigma = {b: {c: NOISE_LEVEL * input_rms(results[_key(c, g, "step", b)], ACTIVE) for c, g in OPTIMAL.items()}
             for b in backends}
    quote.notes += [
        "SS error in this table: mean over joints 1–3 of |e_ss,j| (the paper prints one signed number per "
        "controller); overshoot and rise time: mean over joints 1–3; with noise: mean ± std over seeds "
        f"{list(budget.seeds)}.",
        "noise σ per joint 1/2/3 (N·m): " + "; ".join(
            f"{c} on {b}: {fmt_joints(sigma[b][c])}" for b in backends for c in OPTIMAL),
    ]
    rep.tables.append(quote)

    # ---- differences (figures computed from this run)
    z_pd = _zeta_for_overshoot(QUOTES["noise-free"]["ctc-pd"]["overshoot"])
    kp_pd, kv_pd, _ = OPTIMAL["ctc-pd"]
    kp_pid, kv_pid, ki_pid = OPTIMAL["ctc-pid"]
    th_pd = _theory("ctc-pd", OPTIMAL["ctc-pd"], "step", seconds)
    th_pid = _theory("ctc-pid", OPTIMAL["ctc-pid"], "step", seconds)
    b0 = backends[0]
    step_rms = [_summary(results[_key(c, g, "step", b0)], True)["rms"] for c, g in OPTIMAL.items()]
    sig = np.concatenate([sigma[b][c][:2] for b in backends for c in OPTIMAL])
    limit2 = NOISE_LEVEL * float(_torque_limit()[1])
    ss_noisy = [_scalar(_summary(results[_key(c, g, "step", b0, s)], True), "steady_state")
                for c, g in OPTIMAL.items() for s in budget.seeds]
    slow = {row.row: _slowest_pole("ctc-pid", (row.kp, row.kv, row.ki)) for row in TABLES[0].rows}
    rep.differences = [
        "On the analytic plant (the seed model, exactly the controller's model) every number follows the linear "
        "closed loop ë + K_v ė + K_p e (+ K_i ∫e) = 0 (column \"theory\"): the reproduction is the paper's "
        "equation 56 with the paper's gains; PyBullet differs from it only by the URDF-vs-seed model mismatch.",
        f"Overshoot and rise time are not reproduced: with K_p = {kp_pd:g}, K_v = {kv_pd:g} the PD loop has "
        f"ζ = K_v/(2√K_p) = {kv_pd / (2 * math.sqrt(kp_pd)):.3f}, whose overshoot is "
        f"{fmt(th_pd['overshoot'])}% (rise {fmt(th_pd['rise_time'])} s), not 6.44% (which needs ζ = {z_pd:.3f}, "
        f"i.e. K_v ≈ {2 * z_pd * math.sqrt(kp_pd):.2f} at K_p = {kp_pd:g}); the PID loop {kp_pid:g}/{kv_pid:g}/"
        f"{ki_pid:g} has a zero at −K_i/K_p and overshoots {fmt(th_pid['overshoot'])}% (rise "
        f"{fmt(th_pid['rise_time'])} s), not 1.32%. No step size changes these (the loop is linear); the paper's "
        "loop must differ from its eq 56 (a derivative filter, another meaning of the gains, or other gains than "
        "printed). Nothing was tuned toward the printed numbers.",
        "The tables' RMS errors (10⁻⁹ … 10⁻⁵ rad in most rows) cannot be the RMS of a step response over a run "
        f"that contains the transient: for a 1 rad step the optimal rows give {fmt(min(step_rms))}–"
        f"{fmt(max(step_rms))} rad, in theory as in simulation. They look like errors at the end of the run: our "
        "SS error (last 10%) is the comparable column. It is of the paper's order (10⁻⁵) for the settled PD rows "
        "(Table 5 rows 1–2); the PID rows keep a slow integral mode (slowest closed-loop pole "
        + ", ".join(f"row {k}: {v:.2f} 1/s" for k, v in slow.items())
        + f") that leaves 10⁻⁴–10⁻³ rad after {seconds:g} s.",
        "Inconsistencies in the printed tables, kept as printed: negative RMS errors (Table 4 all rows, Table 6 row "
        "2, the text's \"RMS error = −1.6×10⁻⁵\"), although an RMS is ≥ 0; Table 3 row 1 and Table 5 row 1 print "
        "identical numbers (2.276e-5, −3.81e-5) for different controllers and gains; the text's PD SS error "
        "\"−3^{-5}\" (read −3e-5) differs from Table 5 row 2; the OCR prints \"K_p = 70, K_p = 15\" for K_p, K_v.",
        "Rows with very slow or badly damped loops (Tables 5–6 rows 3–5: K_p = 1; K_v = 40 at K_p = 8, ζ = 7.1; "
        "K_v = 0.5, ζ = 0.088) have not settled at the end of the run: their SS error depends on the run length "
        "and the move size, neither of which the paper gives (its 5.043 and 4.93 rad exceed any plausible move).",
        "40% noise: the paper says neither which signal the 40% refers to nor the noise block's power; our "
        f"σ = 0.4 × RMS(τ) of the same run is {fmt(float(sig.min()))}–{fmt(float(sig.max()))} N·m on joints 1–2. "
        f"The env's default reading (σ = 0.4 × torque limit, {fmt(limit2)} N·m on joint 2) would be "
        f"{fmt(limit2 / float(np.mean([sigma[b][c][1] for b in backends for c in OPTIMAL])), 2)}× stronger. With "
        "our reading the RMS error hardly changes (the step's transient dominates it; the paper: +130%), the SS "
        f"error grows to {fmt(min(ss_noisy), 2)}–{fmt(max(ss_noisy), 2)} rad (paper: 0.0019 and 0.005).",
        "Ramp rows: with the velocity feed-forward of eq 56 the exact-model loop tracks a ramp without steady-state "
        f"error; what remains at the end of our run is the decaying transient of the ramp's end at t = "
        f"{RAMP_SECONDS:g} s.",
    ]

    # ---- plots
    rep.plots.append(("step_responses.png", lambda path: _plot_steps(results, budget, path)))
    return rep


def _torque_limit() -> np.ndarray:
    from armbench.envs.dynamics import load_model

    return np.asarray(load_model(ROBOT).limits.torque, dtype=float)


def _slowest_pole(controller: str, gains: tuple[float, float, float | None]) -> float:
    """Real part of the slowest closed-loop pole of the exact-model loop, 1/s."""
    kp, kv, ki = gains
    den = [1.0, kv, kp, float(ki or 0.0)] if controller == "ctc-pid" and ki else [1.0, kv, kp]
    return float(np.max(np.roots(den).real))


def _scalar(summary: dict[str, Any], quantity: str) -> float:
    v = np.asarray(summary[quantity], dtype=float)
    if quantity == "steady_state":
        return float(np.mean(np.abs(v)))
    return float(np.mean(v))


def _plot_steps(results: dict[str, Any], budget: Budget, path: Path) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.5), sharex=True)
    styles = {"analytic": "-", "pybullet": "--"}
    for r, case in enumerate(("noise-free", f"40% noise, seed {budget.seeds[0]}")):
        for controller, gains in OPTIMAL.items():
            for b in budget.backends:
                key = _key(controller, gains, "step", b, None if r == 0 else budget.seeds[0])
                rec = results[key]
                for j in ACTIVE:
                    axes[r, j].plot(rec.t, rec.q[:, j], styles[b], lw=1.1, label=f"{controller} {b}")
        for j in ACTIVE:
            rec = results[_key("ctc-pd", OPTIMAL["ctc-pd"], "step", budget.backends[0])]
            axes[r, j].plot(rec.t, rec.q_ref[:, j], "k:", lw=1, label="reference")
            axes[r, j].set_title(f"joint {j + 1}, {case}")
            axes[r, j].grid(alpha=0.3)
        axes[r, 0].set_ylabel("q (rad)")
    for j in ACTIVE:
        axes[1, j].set_xlabel("t (s)")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("CTC paper: step PID-CTC (70/15/75) vs PD-CTC (30/4), joints 1–3 (Figures 7 and 9 of the paper)")
    fig.tight_layout()
    save_figure_atomically(fig, path)
    plt.close(fig)


__all__ = ["ACTIVE", "EPISODE_SECONDS", "NAME", "OPTIMAL", "PAPER", "PaperRow", "PaperTable", "QUOTES", "Q_FINAL",
           "RAMP_SECONDS", "TABLES", "build_report", "linear_response", "plan"]
