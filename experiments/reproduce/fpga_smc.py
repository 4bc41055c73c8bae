"""The FPGA SMC paper (Piltan, Kazerouni and Rafie, "Design FPGA-Based Chattering-free Sliding Mode Controller for
PUMA Robot Manipulator"; docs/references.md): conventional SMC vs the chattering-free "PD plus PD partly" SMC, all
six joints, tracking error and chattering, nominal and with parameter uncertainty (Section 4, Figures 23–24).

The paper prints no numbers for this comparison, only claims (transcribed in :data:`CLAIMS` with their figure);
our table gives the numbers behind each claim.

Set-up (choices the paper leaves open):

- reference: a step from home to 50° on every joint (−50° on joint 2, whose upper limit is 45°), the one
  position the paper gives ("the desired position is 50 degrees", Section 4, Figure 27) — the text speaks of
  overshoot, undershoot and rise time, i.e. a step response; run length 5 s;
- controllers (``gains.yaml``, the paper's FPGA gains K_p = 250, K_v = 60 → λ = K_p/K_v, K_b = 60): ``smc``
  (τ_eq + K sgn(S), eqs 98–118), ``smc-cf`` with the boundary-layer "sgn" of the FPGA design (eq 136, sat(S/φ)),
  and ``smc-cf`` with the literal sign of eqs 125–130 (to separate the effect of K_b·S from that of the
  boundary layer); PD sliding surface S = λe + ė (eq 124);
- uncertainty: the env's ``parameter-uncertainty`` (seed model: every AKB constant I1…I23, Im1…Im6, g1…g5 drawn
  uniformly within its published ± tolerance; PyBullet: the rotor inertias within the Im tolerances), several
  seeds, the controller keeping the nominal seed model;
- chattering index: ``metrics.chattering_rate`` (mean |Δτ|/Δt, N·m/s) and ``metrics.chattering_hf_fraction``
  (torque power above 20 Hz / total), both averaged over the six joints; tracking error: RMS over the run and the
  six joints (rad), and the mean |steady-state error| (last 10% of the run);
- no torque clipping (the paper's MATLAB model has no drive limits; the peak |τ|/τ_max is reported).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from armbench.core import metrics
from armbench.core.episodes import EpisodeRecord
from armbench.core.files import pyplot, save_figure_atomically
from armbench.experiments.reproduce.common import (
    BACKEND_LABELS,
    Budget,
    Job,
    Options,
    mean_std,
    run_episode,
)
from armbench.experiments.reproduce.report import (
    Comparison,
    Report,
    Table,
    fmt,
    fmt_pm,
)

#: the reproduction's name (``armbench reproduce fpga-smc``, run folder, report id)
NAME = "fpga-smc"
#: the paper's title (docs/references.md)
PAPER = "Design FPGA-Based Chattering-free Sliding Mode Controller for PUMA Robot Manipulator"
ROBOT = "puma560"
#: step target, rad: 50° on every joint, −50° on joint 2
Q_FINAL = tuple(float(np.deg2rad(x)) for x in (50.0, -50.0, 50.0, 50.0, 50.0, 50.0))
EPISODE_SECONDS = 5.0

#: the compared controllers: label -> (registry name, gain overrides)
CONTROLLERS: dict[str, tuple[str, dict[str, Any]]] = {
    "smc (sign)": ("smc", {}),
    "smc-cf (sat, eq 136)": ("smc-cf", {}),
    "smc-cf (sign, eq 125)": ("smc-cf", {"switching": "sign"}),
}
#: the paper's controller each label stands for
PAPER_NAME = {"smc (sign)": "SMC", "smc-cf (sat, eq 136)": "proposed SMC", "smc-cf (sign, eq 125)": "proposed SMC"}

#: what the paper says about the comparison (Section 4 "Result"; no numbers are printed)
CLAIMS: dict[str, dict[str, str]] = {
    "nominal": {
        "SMC": "high-frequency oscillation (chattering) in certain condition",
        "proposed SMC": "reduces/eliminates chattering, overshoot and undershoot; slower rise time, "
                        "especially joint 1",
        "source": "FPGA SMC paper, Section 4, text of Figure 23 (Trajectory Following: SMC and Proposed SMC)",
    },
    "uncertain": {
        "SMC": "chattering in presence of uncertainty",
        "proposed SMC": "eliminates the chattering, but \"in uncertainty, it has some challenge (in-stability)\"",
        "source": "FPGA SMC paper, Section 4, text of Figure 24 (Disturbance Rejection: SMC and Proposed SMC)",
    },
}
#: numbers the paper does print, from its FPGA timing simulation (not comparable; listed under "not run")
FPGA_NUMBERS = {
    "desired position (deg)": 50.0, "error after 150 ns (deg)": 7.0, "error after 250 ns (deg)": 0.1,
    "source": "FPGA SMC paper, Section 4, Figures 26–30 (FPGA-based controller timing report)",
}


def _key(label: str, backend: str, seed: int | None) -> str:
    return f"{NAME}/{label}/{backend}/" + ("nominal" if seed is None else f"uncertain{seed}")


def _episode(label: str, backend: str, seconds: float, seed: int | None) -> EpisodeRecord:
    from armbench.baselines import make_controller
    from armbench.envs.dynamics import load_model

    name, gains = CONTROLLERS[label]
    ctrl = make_controller(name, load_model(ROBOT), **gains)
    dist = None if seed is None else {"name": "parameter-uncertainty"}
    return run_episode(ROBOT, backend, ctrl, episode_seconds=seconds, seed=0 if seed is None else seed, clip=False,
                       reference="step", q_final=list(Q_FINAL), disturbance=dist)


def plan(budget: Budget, options: Options | None = None) -> list[Job]:
    """Every controller × plant, nominal and on each uncertainty seed."""
    seconds = budget.seconds(EPISODE_SECONDS)
    jobs = []
    for label in CONTROLLERS:
        for b in budget.backends:
            for seed in (None, *budget.seeds):
                jobs.append(Job(_key(label, b, seed), lambda _, lb=label, b=b, s=seed: _episode(lb, b, seconds, s)))
    return jobs


def _summary(rec: EpisodeRecord) -> dict[str, float]:
    e = rec.e
    final = np.asarray(Q_FINAL)
    return {
        "rms": metrics.rms_error_overall(e),
        "ss": float(np.mean(np.abs(metrics.steady_state_error(rec.t, e)))),
        "overshoot": float(np.mean(metrics.overshoot(rec.q, final))),
        "rise_j1": float(metrics.rise_time(rec.t, rec.q, final)[0]),
        "chattering": float(np.mean(metrics.chattering_rate(rec.t, rec.tau))),
        "hf": float(np.mean(metrics.chattering_hf_fraction(rec.t, rec.tau))),
        "peak": rec.peak_torque_ratio(),
        "diverged": float(rec.diverged),
    }


QUANTITIES = (("rms", "RMS e (rad)"), ("ss", "mean |e_ss| (rad)"), ("overshoot", "overshoot (%)"),
              ("rise_j1", "rise time joint 1 (s)"), ("chattering", "chattering rate (N·m/s)"),
              ("hf", "HF fraction > 20 Hz"), ("peak", "peak |τ|/τ_max"))


def build_report(results: dict[str, Any], budget: Budget, options: Options | None = None) -> Report:
    """The FPGA SMC paper's report from the results of :func:`plan`'s jobs."""
    seconds = budget.seconds(EPISODE_SECONDS)
    backends = list(budget.backends)
    seeds = budget.seeds
    rep = Report(NAME, "SMC vs chattering-free SMC on the PUMA 560, all six joints", PAPER, budget=budget.name)
    rep.setup = [
        "Plant: PUMA 560, all six joints; analytic backend = the seed model (RK4, 1 ms) and PyBullet (URDF plant); "
        "controllers on the nominal seed model, at every 1 ms physics step; no torque clipping.",
        f"Reference: step from home to 50° on every joint (−50° on joint 2, upper limit 45°) at t = 0; run length "
        f"{seconds:g} s. The paper gives only the FPGA test's 50° and speaks of overshoot and rise time.",
        "Controllers (gains.yaml; the paper's FPGA K_p = 250, K_v = 60 → λ = 4.17 1/s, K_b = 60): smc = τ_eq + "
        "K sgn(S); smc-cf = τ_eq + K_a sw(S) + K_b S with sw = sat(S/φ), φ = 0.05 rad/s (the FPGA's \"sgn\", eq 136) "
        "or the literal sgn (eq 125); S = λe + ė.",
        f"Uncertainty: `parameter-uncertainty` (seed model: every AKB constant within its published ± tolerance; "
        f"PyBullet: rotor inertias within the Im tolerances), seeds {list(seeds)}, mean ± std over seeds.",
        "Chattering: `metrics.chattering_rate` (Σ|Δτ|/T, N·m/s) and `metrics.chattering_hf_fraction` (power above "
        "20 Hz / total), mean over the six joints; RMS e over the run and the six joints.",
    ]
    summaries = {k: _summary(v) for k, v in results.items() if k.startswith(f"{NAME}/")}
    for case in ("nominal", "uncertain"):
        claims = CLAIMS[case]
        tab = Table(f"{case}: tracking error and chattering", ["controller", "plant", "paper (claim)",
                                                               *[f"ours: {q[1]}" for q in QUANTITIES]],
                    source=claims["source"])
        for label in CONTROLLERS:
            for b in backends:
                keys = [_key(label, b, None)] if case == "nominal" else [_key(label, b, s) for s in seeds]
                cells, ours = [], {}
                for q, _ in QUANTITIES:
                    vals = [summaries[k][q] for k in keys]
                    m, sd = mean_std(vals)
                    ours[q] = vals
                    cells.append(fmt(m) if case == "nominal" else fmt_pm(m, sd, len(vals)))
                claim = claims[PAPER_NAME[label]]
                tab.add([label, BACKEND_LABELS[b], claim, *cells])
                rep.comparisons.append(Comparison(f"{NAME} {case}", f"{label} {b}", "tracking and chattering",
                                                  claim, ours, claims["source"]))
                if any(summaries[k]["diverged"] for k in keys):
                    tab.notes.append(f"{label} on {b}: diverged on some seeds")
        rep.tables.append(tab)

    ratio = Table("chattering-free SMC relative to SMC (ratio of means; target: chattering ≤ 1/5 at RMS within "
                  "20%)", ["case", "controller", "plant", "paper (claim)", "ours: chattering rate ratio",
                                      "ours: HF fraction ratio", "ours: RMS e ratio"])
    for case in ("nominal", "uncertain"):
        for label in list(CONTROLLERS)[1:]:
            for b in backends:
                sds = [None] if case == "nominal" else list(seeds)

                def mean_of(lb: str, q: str, b: str = b, sds: list = sds) -> float:
                    return float(np.mean([summaries[_key(lb, b, s)][q] for s in sds]))

                base = "smc (sign)"
                r = {q: mean_of(label, q) / mean_of(base, q) if mean_of(base, q) > 0 else float("nan")
                     for q in ("chattering", "hf", "rms")}
                ratio.add([case, label, BACKEND_LABELS[b], CLAIMS[case]["proposed SMC"], fmt(r["chattering"]),
                           fmt(r["hf"]), fmt(r["rms"])])
                rep.comparisons.append(Comparison(f"{NAME} ratios", f"{case} {label} {b}", "ratio to smc",
                                                  CLAIMS[case]["proposed SMC"], r, CLAIMS[case]["source"]))
    rep.tables.append(ratio)

    b0 = backends[0]
    nom = {lb: summaries[_key(lb, b0, None)] for lb in CONTROLLERS}
    cf, sm, cf_sign = nom["smc-cf (sat, eq 136)"], nom["smc (sign)"], nom["smc-cf (sign, eq 125)"]
    unc_div = int(sum(summaries[_key(lb, b, s)]["diverged"] for lb in CONTROLLERS for b in backends for s in seeds))
    unc_change = max(abs(float(np.mean([summaries[_key(lb, b, s)]["rms"] for s in seeds]))
                         / summaries[_key(lb, b, None)]["rms"] - 1.0) for lb in CONTROLLERS for b in backends)
    max_os = max(v["overshoot"] for v in nom.values())
    chat_ok = cf["chattering"] < 0.2 * sm["chattering"] and cf["hf"] < 0.5 * sm["hf"]
    rep.differences = [
        "The paper gives no numbers for this comparison, only the claims in the \"paper\" column; ours quantify "
        "them.",
        ("Chattering: reproduced. " if chat_ok else "Chattering: not reproduced on this run. ")
        + f"On {BACKEND_LABELS[b0]} smc's torque has a chattering rate of {fmt(sm['chattering'])} N·m/s (HF "
        f"fraction {fmt(sm['hf'])}); smc-cf with the FPGA's boundary layer (sat) {fmt(cf['chattering'])} N·m/s "
        f"(HF {fmt(cf['hf'])}); smc-cf with the literal sgn of eq 125 {fmt(cf_sign['chattering'])} N·m/s (HF "
        f"{fmt(cf_sign['hf'])}): the chattering goes with the switching function (sign vs boundary layer), the "
        "K_b·S term alone does not remove it.",
        ("Rise time: not reproduced. The paper says the proposed controller rises more slowly, especially on "
         f"joint 1; ours rises faster (joint 1: {fmt(cf['rise_j1'])} s vs {fmt(sm['rise_j1'])} s) because "
         "K_b·S = 250 e + 60 ė adds a strong PD action to the same switching gain"
         if cf["rise_j1"] < sm["rise_j1"] else
         f"Rise time: as the paper says, the proposed controller rises more slowly on joint 1 "
         f"({fmt(cf['rise_j1'])} s vs {fmt(sm['rise_j1'])} s)")
        + f". No torque limits are applied (peak |τ|/τ_max = {fmt(cf['peak'])} for smc-cf, {fmt(sm['peak'])} for "
        "smc at the step; real drives would saturate). The paper's K, K_a, φ are not given (ours: gains.yaml).",
        f"Overshoot: at most {fmt(max_os)}% for any controller on our step (the paper: the proposed one removes "
        "overshoot and undershoot, SMC has them).",
        "Uncertainty: the paper reports \"some challenge (in-stability)\" of the proposed controller under "
        f"uncertainty; ours has {unc_div} diverged run(s) over all seeds, controllers and plants, and the RMS error "
        f"changes by at most {fmt(100 * unc_change, 2)}% from nominal: the AKB tolerances are a mild perturbation "
        "for a model-based SMC, and the paper does not say what its uncertainty was.",
    ]
    rep.not_run = [
        "The FPGA timing figures (63.6 MHz, 15.7 ns delay, the 50° step simulated over 1000 ns with the error "
        "7° → 0.1° → 0°; Section 4, Figures 25–30): a hardware-timing simulation, which `armbench export-hdl` "
        "addresses (docs/hdl.md), not a closed-loop experiment this command can compare.",
    ]
    rep.plots.append(("torques.png", lambda path: _plot(results, budget, path)))
    return rep


def _plot(results: dict[str, Any], budget: Budget, path: Path) -> None:
    plt = pyplot()
    b = budget.backends[0]
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.5), sharex=True)
    for label in CONTROLLERS:
        rec = results[_key(label, b, None)]
        for j in range(3):
            axes[0, j].plot(rec.t, rec.q[:, j], lw=1, label=label)
            axes[1, j].plot(rec.t, rec.tau[:, j], lw=0.6, label=label)
    rec = results[_key(next(iter(CONTROLLERS)), b, None)]
    for j in range(3):
        axes[0, j].plot(rec.t, rec.q_ref[:, j], "k:", lw=1, label="reference")
        axes[0, j].set_title(f"joint {j + 1} position (rad)")
        axes[1, j].set_title(f"joint {j + 1} torque (N·m)")
        axes[1, j].set_xlabel("t (s)")
        axes[1, j].set_xlim(0, min(1.0, float(rec.t[-1])))
        for ax in axes[:, j]:
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"FPGA SMC paper: SMC vs chattering-free SMC, nominal, {BACKEND_LABELS[b]} (joints 1–3; torques: "
                 "first second)")
    fig.tight_layout()
    save_figure_atomically(fig, path)
    plt.close(fig)


__all__ = ["CLAIMS", "CONTROLLERS", "EPISODE_SECONDS", "FPGA_NUMBERS", "NAME", "PAPER", "Q_FINAL", "build_report",
           "plan"]
