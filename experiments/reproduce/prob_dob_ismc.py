"""The P-Rob paper ("P-Rob Six-Degree-of-Freedom Robot Manipulator Dynamics Modeling and Anti-Disturbance
Control"; docs/references.md): Table 1, the tracking of joint 1 under three disturbances with the disturbance
observer + integral sliding mode controller ("dob-ismc").

Set-up (Section IV): every joint starts at rest at θ0 = 0.5 rad and tracks θd = sin(πt); the controller is
dob-ismc with the paper's μ = 10, c = 8, k = 5, ζ = 6 (``gains.yaml``; the observer matrix X, which the paper
leaves open, is armbench's X = Ω^½ M̂(0) Ω^½ with ω_o = 20 rad/s, see :mod:`armbench.baselines.dob_ismc`);
the disturbances d1 = 3, d2 = 3 + sin t/(1 + t), d3 = 3 + t/(1 + t) N·m are added to every joint's torque (the
env's ``constant``, ``seed002-d2``, ``seed002-d3``).

Definitions (the paper's, made precise):

- e: "the deviation between the actual trajectory and the desired trajectory for each data point and finally
  adding and averaging them" — the mean of |θd − θ| over every sample of the run (1 ms), joint 1, rad;
- t, "the time to reach stable tracking": the time after which |e_1(t)| stays within a band of 0.02 rad (2% of
  θd's 1 rad amplitude, the 2% rule of ``metrics.settling_time``), interpolated at the band crossing;
- run length 10 s (the paper gives none; Simulink's default stop time). e is transient-dominated, so it scales
  about as 1/run length; ∫|e_1| dt is reported too, it does not depend on the run length once settled.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from armbench.core import metrics
from armbench.core.episodes import EpisodeRecord
from armbench.core.files import pyplot, save_figure_atomically
from armbench.core.metrics import last_exit_time
from armbench.experiments.reproduce.common import (
    BACKEND_LABELS,
    Budget,
    Job,
    Options,
    run_episode,
)
from armbench.experiments.reproduce.report import (
    Comparison,
    Report,
    Table,
    fmt,
    fmt_paper,
)

#: the reproduction's name (``armbench reproduce prob-dob-ismc``, run folder, report id)
NAME = "prob-dob-ismc"
#: the paper's title (docs/references.md)
PAPER = "P-Rob Six-Degree-of-Freedom Robot Manipulator Dynamics Modeling and Anti-Disturbance Control"
ROBOT = "prob"
CONTROLLER = "dob-ismc"
#: run length, s
EPISODE_SECONDS = 10.0
#: the band of "stable tracking", rad (2% of the sine's 1 rad amplitude)
BAND = 0.02
#: the joint Table 1 reports (0-based): "only the simulation results of joint 1 ... are represented"
JOINT = 0
#: the observer estimates are compared with d from this time on (after the observer's transient), s
DOB_FROM = 1.0

#: the three disturbances of Table 1 as env specs (N·m on every joint)
DISTURBANCES: dict[str, dict[str, Any]] = {
    "d1": {"name": "constant", "value": 3.0},
    "d2": {"name": "seed002-d2"},
    "d3": {"name": "seed002-d3"},
}
#: the disturbances' formulas, for the table and for the observer's error
FORMULAS = {"d1": "3", "d2": "3 + sin t/(1 + t)", "d3": "3 + t/(1 + t)"}

#: Table 1 ("Tracking analysis under different disturbances", Section IV): e (rad) and t (s) per disturbance
TABLE1: dict[str, dict[str, float]] = {
    "d1": {"e": 0.0484, "t": 1.21},
    "d2": {"e": 0.0625, "t": 1.96},
    "d3": {"e": 0.0750, "t": 3.13},
}
TABLE1_SOURCE = "P-Rob paper, Section IV (Analysis of simulation results), Table 1 \"Tracking analysis under " \
                "different disturbances\" (joint 1; d1 = 3, d2 = 3 + sin t/(1 + t), d3 = 3 + t/(1 + t))"
#: the paper's gains (Section IV): μ = diag(10, …), c = diag(8, …), k = diag(5, …), ξ (= ζ) = diag(6, …)
GAINS = {"mu": 10.0, "c": 8.0, "k": 5.0, "zeta": 6.0}


def disturbance_value(name: str, t: np.ndarray) -> np.ndarray:
    """d(t) of Table 1's disturbance ``name``, N·m (T,)."""
    t = np.asarray(t, dtype=float)
    if name == "d1":
        return np.full_like(t, 3.0)
    if name == "d2":
        return 3.0 + np.sin(t) / (1.0 + t)
    if name == "d3":
        return 3.0 + t / (1.0 + t)
    raise ValueError(f"unknown disturbance {name!r}; accepted: {list(DISTURBANCES)}")


#: the plant + controller model of each column: the paper's model on both plants (on the analytic plant it is the
#: plant's own), and on PyBullet also the plant's own URDF model (:func:`armbench.envs.dynamics.controller_model`)
RUNS = {"analytic": ("analytic", "paper"), "pybullet": ("pybullet", "paper"), "pybullet-plant": ("pybullet", "plant")}
RUN_LABELS = {"analytic": BACKEND_LABELS["analytic"], "pybullet": "PyBullet (URDF), paper model",
              "pybullet-plant": "PyBullet (URDF), plant model"}


def _runs(backends: tuple[str, ...]) -> list[str]:
    """The columns a budget's plants give: every plant with the paper's model, PyBullet with the plant's too."""
    return [r for r, (b, _) in RUNS.items() if b in backends]


def _key(dist: str, run: str) -> str:
    return f"{NAME}/{CONTROLLER}/{dist}/{run}"


def _episode(dist: str, run: str, seconds: float) -> EpisodeRecord:
    from armbench.baselines import make_controller
    from armbench.envs.dynamics import controller_model

    backend, model = RUNS[run]
    ctrl = make_controller(CONTROLLER, controller_model(ROBOT, model, backend), **GAINS)
    return run_episode(ROBOT, backend, ctrl, episode_seconds=seconds, clip=False, reference="sine",
                       initial_state=np.full(6, 0.5), disturbance=DISTURBANCES[dist],
                       extra=lambda c: {"d_hat": c.d_hat})


def plan(budget: Budget, options: Options | None = None) -> list[Job]:
    """One episode per disturbance and plant."""
    seconds = budget.seconds(EPISODE_SECONDS)
    return [Job(_key(d, r), lambda _, d=d, r=r: _episode(d, r, seconds))
            for d in DISTURBANCES for r in _runs(budget.backends)]


def _summary(rec: EpisodeRecord, dist: str) -> dict[str, Any]:
    e = rec.e
    abs_e = np.abs(e)
    after = rec.t >= min(DOB_FROM, float(rec.t[-1]))
    d = disturbance_value(dist, rec.t)
    return {
        "e": float(np.mean(abs_e[:, JOINT])),
        "t": last_exit_time(rec.t, e[:, JOINT], BAND),
        "integral": float(np.sum(abs_e[:, JOINT]) * (rec.t[1] - rec.t[0])) if rec.t.size > 1 else 0.0,
        "e_all": float(np.mean(abs_e)),
        "t_worst": max(last_exit_time(rec.t, e[:, j], BAND) for j in range(e.shape[1])),
        "rms": float(metrics.rms_error(e[:, JOINT])[0]),
        "dob_rms": float(metrics.dob_rms_error(rec.extra["d_hat"][after, JOINT], d[after])[0]),
        "peak_torque_ratio": rec.peak_torque_ratio(),
        "last_second": float(np.max(abs_e[rec.t >= rec.t[-1] - 1.0])),
        "last_second_1": float(np.max(abs_e[rec.t >= rec.t[-1] - 1.0, JOINT])),
        "diverged": rec.diverged,
    }


def build_report(results: dict[str, Any], budget: Budget, options: Options | None = None) -> Report:
    """The P-Rob paper's report from the results of :func:`plan`'s jobs."""
    seconds = budget.seconds(EPISODE_SECONDS)
    backends = _runs(budget.backends)
    rep = Report(NAME, "disturbance observer + integral sliding mode on the P-Rob (Table 1)", PAPER,
                 budget=budget.name)
    rep.setup = [
        "Plant: P-Rob, all six joints; analytic backend = the seed model (the paper's Simulink model; RK4, 1 ms) and "
        "PyBullet (URDF plant). Controller `dob-ismc` (eqs 67–90) with the paper's μ = 10, c = 8, k = 5, ζ = 6, "
        "handed the seed model (the paper's) on both plants and, on PyBullet, also the plant's own URDF model "
        "(`plant`, what an engineer with an identified arm would use); "
        "e linear prediction: the exact-model closed loop ë + c ė + k e = 0 from e(0) = −0.5 rad, "
        "ė(0) = π rad/s; the observer matrix X (not given by the paper) is armbench's X = Ω^½ M̂(0) Ω^½, "
        "ω_o = 20 rad/s. It runs at every 1 ms physics step; no torque clipping.",
        "θ0 = 0.5 rad on every joint at rest, θd = sin(πt) on every joint; the disturbance is added to every "
        f"joint's torque; run length {seconds:g} s (not given by the paper).",
        "e: mean over the run's samples of |θd − θ|, joint 1 (the paper: \"the deviation ... for each data point and "
        f"finally adding and averaging them\"), rad. t (time to stable tracking): the time after which |e_1| stays "
        f"≤ {BAND:g} rad (2% of the sine's amplitude), interpolated at the band crossing, s. ∫|e_1| dt: rad·s.",
    ]
    tab = Table("Table 1: joint 1 tracking under d1, d2, d3",
                ["d", "d(t) (N·m)", "e paper", *[f"e ours {RUN_LABELS[b]}" for b in backends],
                 "e linear prediction", "t paper (s)", *[f"t ours {RUN_LABELS[b]} (s)" for b in backends],
                 *[f"∫|e_1|dt {RUN_LABELS[b]} (rad·s)" for b in backends]],
                source=TABLE1_SOURCE)
    extra = Table("All joints and the observer (not in the paper)",
                  ["d", "plant", "mean |e| all joints (rad)", f"t worst joint (s, band {BAND:g} rad)",
                   f"RMS(d̂_1 − d_1), t ≥ {DOB_FROM:g} s (N·m)", "max |e_1| last second (rad)",
                   "max |e| last second, all joints (rad)",
                   "peak |τ|/τ_max", "diverged"])
    summaries = {(d, b): _summary(results[_key(d, b)], d) for d in DISTURBANCES for b in backends}
    predicted = linear_prediction(seconds)
    for d, paper in TABLE1.items():
        s = {b: summaries[(d, b)] for b in backends}
        tab.add([d, FORMULAS[d], fmt_paper(paper["e"]), *[fmt(s[b]["e"]) for b in backends], fmt(predicted),
                 fmt_paper(paper["t"]),
                 *[fmt(s[b]["t"]) for b in backends], *[fmt(s[b]["integral"]) for b in backends]])
        rep.comparisons.append(Comparison("Table 1", d, "mean |e_1| (rad)", paper["e"],
                                          {b: s[b]["e"] for b in backends}, TABLE1_SOURCE))
        rep.comparisons.append(Comparison("Table 1", d, "time to stable tracking (s)", paper["t"],
                                          {b: s[b]["t"] for b in backends}, TABLE1_SOURCE))
        for b in backends:
            extra.add([d, RUN_LABELS[b], fmt(s[b]["e_all"]), fmt(s[b]["t_worst"]), fmt(s[b]["dob_rms"]),
                       fmt(s[b]["last_second_1"]), fmt(s[b]["last_second"]), fmt(s[b]["peak_torque_ratio"]),
                       "yes" if s[b]["diverged"] else "no"])
    extra.notes.append("On PyBullet with the paper model the observer estimates the external d plus the "
                       "URDF-vs-seed model mismatch, so "
                       "d̂ − d there is mostly that mismatch, not an estimation error.")
    rep.tables += [tab, extra]

    b0 = backends[0]
    es = [summaries[(d, b0)]["e"] for d in DISTURBANCES]
    ts = [summaries[(d, b0)]["t"] for d in DISTURBANCES]
    integ = float(np.mean([summaries[(d, b0)]["integral"] for d in DISTURBANCES]))
    roots = np.sort(np.roots([1.0, GAINS["c"], GAINS["k"]]).real)
    same = (max(es) - min(es)) <= 0.05 * max(es) and (max(ts) - min(ts)) <= 0.05 * max(max(ts), 1e-9)
    rep.differences = [
        (f"On the seed model ours hardly depend on the disturbance (e = {_range(es)} rad, t = {_range(ts)} s on "
         f"{RUN_LABELS[b0]}), while the paper's grow from d1 to d3. "
         if same else
         f"On the seed model ours vary with the disturbance (e = {_range(es)} rad, t = {_range(ts)} s on "
         f"{RUN_LABELS[b0]}); the paper's grow from d1 to d3. ")
        + "With s(0) = 0 (eq 77) and the observer compensating d, the error follows the sliding surface's own "
        "dynamics ë + c ė + k e = 0 from e(0) = −0.5 rad, ė(0) = π rad/s (poles "
        f"{roots[0]:.2f} and {roots[1]:.2f} 1/s): the slow pole sets t, and the observer's residual d − d̂ "
        "(table above) is small. The paper's growth with the disturbance suggests a slower observer (X is not "
        "given) or a different definition of e.",
        "e depends on the run length, which the paper does not give: the error is a transient, so "
        f"∫|e_1| dt ≈ {fmt(integ)} rad·s is what our runs fix; the paper's e would correspond to runs of "
        + ", ".join(f"{integ / TABLE1[d]['e']:.1f} s ({d})" for d in TABLE1)
        + f" with our transient. We report the {seconds:g} s run and did not adjust it.",
        f"t needs a band the paper does not state; ours is {BAND:g} rad. A wider band gives a shorter t (the slow "
        f"mode decays as exp({roots[1]:.2f} t)).",
        "The paper's experiment (10 ping-pong ball runs, the 1.273 s mean time difference) is a hardware "
        "measurement and is not reproduced.",
    ]
    if "pybullet" in backends:
        rec = results[_key("d1", "pybullet")]
        per_joint = [last_exit_time(rec.t, rec.e[:, j], BAND) for j in range(rec.e.shape[1])]
        never = [j + 1 for j in range(rec.e.shape[1]) if abs(rec.e[-1, j]) > BAND]
        text = (f"PyBullet with the paper model: joint 1 behaves as on the seed model (e = "
                f"{fmt(summaries[('d1', 'pybullet')]['e'])} rad); the other joints carry the URDF-vs-seed model "
                "mismatch, which the observer only partly absorbs (time to the band per joint under d1: "
                + ", ".join(f"j{j + 1} {fmt(v)} s" for j, v in enumerate(per_joint))
                + (f"; joints {never} are still outside it at the end" if never else "") + ").")
        if ("d1", "pybullet-plant") in summaries:
            plant = results[_key("d1", "pybullet-plant")]
            worst = max(last_exit_time(plant.t, plant.e[:, j], BAND) for j in range(plant.e.shape[1]))
            outside = [j + 1 for j in range(plant.e.shape[1]) if abs(plant.e[-1, j]) > BAND]
            text += (f" With the plant's own model every joint is in the band from {fmt(worst)} s on."
                     if not outside else
                     f" With the plant's own model joints {outside} are still outside the band at the end too.")
        rep.differences.insert(3, text + " The paper has no URDF plant.")
    rep.plots.append(("joint1_error.png", lambda path: _plot(results, budget, path)))
    return rep


def linear_prediction(seconds: float, dt: float = 1e-3) -> float:
    """Mean |e_1| (rad) over ``seconds`` of the exact-model closed loop: with s(0) = 0 and the observer compensating
    d, e follows the sliding surface ë + c ė + k e = 0 from e(0) = −0.5 rad, ė(0) = π rad/s (sampled at ``dt``)."""
    c, k = GAINS["c"], GAINS["k"]
    r1, r2 = np.roots([1.0, c, k]).real
    e0, ed0 = -0.5, np.pi
    a = (ed0 - r2 * e0) / (r1 - r2)
    t = np.arange(int(round(seconds / dt)) + 1) * dt
    return float(np.mean(np.abs(a * np.exp(r1 * t) + (e0 - a) * np.exp(r2 * t))))


def _range(values: list[float]) -> str:
    """``a–b``, or ``a`` when both ends print the same."""
    lo, hi = fmt(min(values)), fmt(max(values))
    return lo if lo == hi else f"{lo}–{hi}"


def _plot(results: dict[str, Any], budget: Budget, path: Path) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    styles = {"analytic": "-", "pybullet": "--", "pybullet-plant": ":"}
    for d in DISTURBANCES:
        for b in _runs(budget.backends):
            rec = results[_key(d, b)]
            axes[0].plot(rec.t, rec.e[:, JOINT], styles[b], lw=1, label=f"{d} {b}")
            axes[1].plot(rec.t, rec.extra["d_hat"][:, JOINT], styles[b], lw=1, label=f"d̂ {d} {b}")
        rec = results[_key(d, budget.backends[0])]
        axes[1].plot(rec.t, disturbance_value(d, rec.t), "k:", lw=1)
    axes[0].axhspan(-BAND, BAND, color="g", alpha=0.1, label=f"±{BAND:g} rad")
    axes[0].set(xlabel="t (s)", ylabel="e_1 (rad)", title="joint 1 tracking error (paper Fig. 12)")
    axes[1].set(xlabel="t (s)", ylabel="N·m", title="joint 1 observer estimate vs d (dotted; paper Fig. 10)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure_atomically(fig, path)
    plt.close(fig)


__all__ = ["BAND", "DISTURBANCES", "EPISODE_SECONDS", "GAINS", "NAME", "PAPER", "RUNS", "TABLE1", "build_report",
           "disturbance_value", "linear_prediction", "plan"]
