"""The fuzzy-hybrid paper ("Design Modified Fuzzy Hybrid Technique: Tuning By GDO"; docs/references.md): the fuzzy
hybrid controller ("fuzzy-hybrid", eqs 62–68) with gradient-descent-tuned gains vs its manual gains, and vs the
sliding-mode controller the paper compares it with; steady-state error without and with the 40% band-limited noise.

The paper prints no numbers, only claims (:data:`CLAIMS`). Tuned gains (the paper's "GDO": its sliding surface
slope λ and gain updating factors, tuned off line):

- from a gains file written by ``armbench tune`` (``Options.tuned_gains``, the ``--tuned-gains`` option) if given;
- else from :func:`armbench.baselines.tuning.tune` run here: fuzzy-hybrid has no torch law, so the tuner's
  gradient method for it is SPSA (simultaneous-perturbation gradient descent) on the analytic seed-model plant,
  on the tuner's noise-free ``puma-step`` tuning task (the CTC paper's step to (1, −1, 1) rad), tuning λ, K_D and W
  (the tuner's defaults for this controller) from the manual gains, seed 0. The noisy runs below are seeds the
  tuner never saw.

If the tuner is missing or fails, the tuned rows are marked "not run" with the reason; no number is invented.

Evaluation: the set-up of the CTC paper's reproduction (:mod:`~armbench.experiments.reproduce.ctc_matlab`) —
PUMA 560, joints 1–3 active (wrist locked: "the first, second, and third joints are moved from home to final
position"), step home → (1, −1, 1) rad, 5 s, no torque clipping; the 40% noise as there (σ_j = 0.4 × RMS of
joint j's torque in the same controller's noise-free run, held 0.1 s, joints 1–3), several seeds. SS error:
signed mean of e over the last 10% of the run.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
from armbench.core import metrics
from armbench.core.episodes import EpisodeRecord
from armbench.core.files import pyplot, save_figure_atomically
from armbench.core.scenarios import NOISE_LEVEL
from armbench.experiments.reproduce.common import (
    BACKEND_LABELS,
    Budget,
    Job,
    Options,
    input_rms,
    mean_std,
    noise_spec,
    run_episode,
)
from armbench.experiments.reproduce.report import (
    Comparison,
    Report,
    Table,
    fmt,
    fmt_joints,
    fmt_pm,
)

#: the reproduction's name (``armbench reproduce fuzzy-gdo``, run folder, report id)
NAME = "fuzzy-gdo"
#: the paper's title (docs/references.md)
PAPER = "Design Modified Fuzzy Hybrid Technique: Tuning By GDO"
# the fuzzy-hybrid reproduction re-uses the CTC one's step task (robot, active joints, final position, episode length)
from armbench.experiments.reproduce.ctc_matlab import ACTIVE, EPISODE_SECONDS, Q_FINAL, ROBOT  # noqa: E402

#: the paper's proposed controller and its comparison
CONTROLLER = "fuzzy-hybrid"
BASELINE = "smc"
#: the tuner's settings when it is run here
TUNE_SCENARIO = "puma-step"
TUNE_METHOD = "spsa"
TUNE_ITERATIONS = 30
TUNE_KEY = f"{NAME}/tune"

#: what the paper says (Section IV, Results and discussion; no numbers are printed)
CLAIMS: dict[str, str] = {
    "steady_state": "\"The GDA proposed gives significant steady state error performance when compared to SMC\"",
    "noise_free_torque": "GDA proposed and SMC both eliminate the chattering without disturbance (Figure 6)",
    "noise_torque": "with 40% disturbance both controllers have oscillation (Figure 7)",
    "noise_tracking": "40% band-limited white noise: \"fairly fluctuations in trajectory responses\" (Figure 5)",
    "tuning": "λ and the gain updating factors computed by gradient descent (Figures 2–3); the abstract compares "
              "manual tuning with gradient-descent tuning",
    "source": "fuzzy-hybrid paper, Section IV (Results and discussion), Figures 2–7 and the last sentence before the "
              "conclusion",
}


# ----------------------------------------------------------------------------------------- tuned gains
def load_gains_file(path: str | Path) -> dict[str, Any]:
    """A gains file of ``armbench tune`` (``gains.yaml``): ``{"controller", "gains", "source"}``; ``ValueError`` if
    it is not one for the PUMA 560."""
    import yaml
    from armbench.core.errors import yaml_problem

    try:
        doc = yaml.safe_load(Path(path).read_text(encoding="utf-8")) or {}
    except yaml.YAMLError as exc:
        raise ValueError(f"{path}: malformed YAML ({yaml_problem(exc)})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("gains"), dict) or "controller" not in doc:
        raise ValueError(f"{path}: not a gains file of `armbench tune` (needs 'controller' and a 'gains' mapping)")
    if doc["controller"] != CONTROLLER:
        raise ValueError(f"{path}: gains of controller {doc['controller']!r}; {NAME} tunes {CONTROLLER!r}")
    if not isinstance(doc.get("task") or doc.get("scenario") or {}, dict):
        raise ValueError(f"{path}: 'task' must be the mapping `armbench tune` writes")
    if doc.get("robot", ROBOT) != ROBOT:
        raise ValueError(f"{path}: tuned for robot {doc.get('robot')!r}, {NAME} runs on {ROBOT!r}")
    method = doc.get("method", "?")
    task = (doc.get("task") or doc.get("scenario") or {}).get("name", "?")  # "scenario": files of older versions
    return {"controller": str(doc["controller"]), "gains": dict(doc["gains"]), "tuned": list(doc.get("tuned", [])),
            "source": f"gains file {path} (method {method}, tuning task {task})", "summary": [],
            "cost": doc.get("cost")}


def _tune(budget: Budget, options: Options) -> dict[str, Any]:
    """The tuned gains: from the gains file if given, else by running the tuner; ``{"error": ...}`` on failure."""
    if options.tuned_gains:
        try:
            return load_gains_file(options.tuned_gains)
        except (OSError, ValueError) as exc:
            return {"error": f"cannot use --tuned-gains {options.tuned_gains}: {exc}"}
    try:
        from armbench.baselines.tuning import TuneSettings, get_task, tune
    except ImportError as exc:
        return {"error": f"armbench.baselines.tuning is not importable ({exc})"}
    iterations = budget.tune_iterations or TUNE_ITERATIONS
    try:
        task = get_task(TUNE_SCENARIO)
        if budget.seconds_factor != 1.0:
            task = dataclasses.replace(task, name=f"{task.name}-short",
                                       episode_seconds=budget.seconds(task.episode_seconds))
        result = tune(CONTROLLER, task, TuneSettings(method=TUNE_METHOD, plant="analytic", tune_seeds=(0,),
                                                     held_out_seeds=(1,), iterations=iterations, seed=0,
                                                     progress=options.progress))
    except Exception as exc:  # noqa: BLE001 - any failure of the tuner is reported, not raised
        return {"error": f"the tuner failed: {type(exc).__name__}: {exc}"}
    gains = {**{k: v for k, v in result.fixed.items()}, **result.tuned_gains}
    return {"controller": CONTROLLER, "gains": gains, "tuned": list(result.space.names),
            "source": f"armbench.baselines.tuning.tune({CONTROLLER!r}, {task.name!r}, TuneSettings("
                      f"method={TUNE_METHOD!r}, plant='analytic', iterations={iterations}, seed=0))",
            "summary": result.summary_lines(), "result": result, "scenario_seconds": task.episode_seconds,
            "cost": {"seed_gains": result.cost("seed", "tune"), "tuned_gains": result.cost("tuned", "tune"),
                     "reduction_percent": result.reduction("tune")}}


# ---------------------------------------------------------------------------------------------- runs
#: the evaluated variants: the tuned controller with its manual gains, with its tuned gains, and SMC
VARIANTS = ("manual", "tuned", "smc")


def _variant(label: str, results: dict[str, Any]) -> tuple[str, dict[str, Any]] | None:
    """(controller, gains) of a variant; ``None`` for the tuned one when the tuning did not run."""
    tuned = results.get(TUNE_KEY) or {}
    if label == "smc":
        return BASELINE, {}
    if label == "manual":
        return tuned.get("controller", CONTROLLER), {}
    if "error" in tuned or "gains" not in tuned:
        return None
    return tuned["controller"], dict(tuned["gains"])


def _key(label: str, backend: str, seed: int | None) -> str:
    return f"{NAME}/{label}/{backend}/" + ("nominal" if seed is None else f"noise{seed}")


def _episode(label: str, backend: str, seconds: float, seed: int | None, results: dict[str, Any]) -> Any:
    from armbench.baselines import make_controller
    from armbench.envs.dynamics import load_model

    spec = _variant(label, results)
    if spec is None:
        return None
    dist = None
    if seed is not None:
        twin = results[_key(label, backend, None)]
        dist = noise_spec(input_rms(twin, ACTIVE), ACTIVE)
    ctrl = make_controller(spec[0], load_model(ROBOT), **spec[1])
    return run_episode(ROBOT, backend, ctrl, episode_seconds=seconds, seed=0 if seed is None else seed, clip=False,
                       reference="step", q_final=list(Q_FINAL), active_joints=ACTIVE, disturbance=dist)


def plan(budget: Budget, options: Options | None = None) -> list[Job]:
    """The tuning (or the gains file), then every variant × plant, noise-free and on each noise seed."""
    options = options or Options()
    seconds = budget.seconds(EPISODE_SECONDS)
    jobs = [Job(TUNE_KEY, lambda _: _tune(budget, options))]
    for label in VARIANTS:
        for b in budget.backends:
            for seed in (None, *budget.seeds):
                jobs.append(Job(_key(label, b, seed),
                                lambda res, lb=label, b=b, s=seed: _episode(lb, b, seconds, s, res)))
    return jobs


def _summary(rec: EpisodeRecord) -> dict[str, Any]:
    a = list(ACTIVE)
    e = rec.e[:, a]
    ss = metrics.steady_state_error(rec.t, e)
    return {"ss": ss, "ss_abs": float(np.mean(np.abs(ss))), "rms": metrics.rms_error_overall(e),
            "chattering": float(np.mean(metrics.chattering_rate(rec.t, rec.tau[:, a]))),
            "peak": rec.peak_torque_ratio(a), "diverged": rec.diverged}


def _fmt_gains(gains: dict[str, Any], names: list[str]) -> str:
    def one(v: Any) -> str:
        arr = np.atleast_1d(np.asarray(v, dtype=float))
        return fmt(float(arr[0]), 4) if np.all(arr == arr[0]) else "[" + ", ".join(fmt(x, 3) for x in arr) + "]"

    return ", ".join(f"{k} = {one(gains[k])}" for k in names if k in gains)


def build_report(results: dict[str, Any], budget: Budget, options: Options | None = None) -> Report:
    """The fuzzy-hybrid paper's report from the results of :func:`plan`'s jobs."""
    from armbench.baselines import default_gains

    seconds = budget.seconds(EPISODE_SECONDS)
    backends = list(budget.backends)
    seeds = budget.seeds
    tuned = results.get(TUNE_KEY) or {"error": "the tuning job did not run"}
    controller = tuned.get("controller", CONTROLLER)
    names = tuned.get("tuned") or ["lam", "kd", "w"]
    manual = default_gains(ROBOT, controller)
    rep = Report(NAME, "GDO-tuned vs manual gains of the fuzzy hybrid controller (PUMA 560)", PAPER,
                 budget=budget.name)
    rep.setup = [
        "Plant: PUMA 560, joints 1–3 active, wrist locked at home; analytic backend = the seed model (RK4, 1 ms) and "
        "PyBullet (URDF plant); controllers on the nominal seed model at every 1 ms physics step; no clipping. (The "
        "paper's plant is a \"continuum robot\" whose model it does not give; armbench runs it on the PUMA.)",
        f"Step home → (1, −1, 1) rad on joints 1–3 at t = 0 (as in the CTC paper); run length {seconds:g} s. SS error: "
        "signed mean of e = q_d − q over the last 10% of the run, joints 1 / 2 / 3 (rad); mean |e_ss| over the "
        "three; RMS over the run; chattering rate Σ|Δτ|/T (N·m/s), mean over joints 1–3.",
        f"40% noise: band-limited white noise on joints 1–3, σ_j = 0.4 × RMS of joint j's torque in the same "
        f"controller's noise-free run, held 0.1 s; seeds {list(seeds)} (mean ± std).",
        f"Manual gains: gains.yaml ({controller}: {_fmt_gains(manual, names)}; smc: gains.yaml). Tuned gains: "
        + (tuned["source"] if "error" not in tuned else "not available (see Not run)") + ".",
    ]
    if "summary" in tuned and tuned["summary"]:
        rep.setup.append("Tuner output: " + " / ".join(tuned["summary"][1:4]))

    tab = Table("steady-state error without and with 40% noise",
                ["controller", "gains", "plant", "paper (claim)", "ours: SS 1/2/3 noise-free (rad)",
                 "ours: mean |e_ss| noise-free", "ours: mean |e_ss| 40% noise", "ours: RMS e noise-free",
                 "ours: RMS e 40% noise", "ours: chattering noise-free (N·m/s)",
                 "ours: chattering 40% noise (N·m/s)"], source=CLAIMS["source"])
    paper_cell = {"manual": "manual tuning (compared in the abstract)",
                  "tuned": CLAIMS["steady_state"] + " — better SS error than SMC",
                  "smc": "the comparison: worse SS error than the GDA-tuned controller"}
    display = {"manual": f"{controller} manual", "tuned": f"{controller} GDO-tuned", "smc": f"{BASELINE} manual"}
    means: dict[tuple[str, str], dict[str, float]] = {}
    for label in VARIANTS:
        spec = _variant(label, results)
        gains_cell = ("—" if spec is None else
                      _fmt_gains({**default_gains(ROBOT, spec[0]), **spec[1]},
                                 names if spec[0] == controller else ["lam", "k"]))
        for b in backends:
            if spec is None or results.get(_key(label, b, None)) is None:
                tab.add([display[label], gains_cell, BACKEND_LABELS[b], paper_cell[label], *["not run"] * 7])
                continue
            nom = _summary(results[_key(label, b, None)])
            noisy = [_summary(results[_key(label, b, s)]) for s in seeds]
            ss_m, ss_s = mean_std([x["ss_abs"] for x in noisy])
            rms_m, rms_s = mean_std([x["rms"] for x in noisy])
            ch_m, ch_s = mean_std([x["chattering"] for x in noisy])
            means[(label, b)] = {"ss": nom["ss_abs"], "ss_noise": ss_m}
            tab.add([display[label], gains_cell, BACKEND_LABELS[b], paper_cell[label], fmt_joints(nom["ss"]),
                     fmt(nom["ss_abs"]), fmt_pm(ss_m, ss_s, len(seeds)), fmt(nom["rms"]),
                     fmt_pm(rms_m, rms_s, len(seeds)), fmt(nom["chattering"]), fmt_pm(ch_m, ch_s, len(seeds))])
            rep.comparisons.append(Comparison(NAME, f"{display[label]} {b}", "steady-state error (rad)",
                                              paper_cell[label],
                                              {"noise_free": nom["ss"], "noise_free_abs_mean": nom["ss_abs"],
                                               "noise_abs_mean_per_seed": [x["ss_abs"] for x in noisy],
                                               "rms_noise_free": nom["rms"],
                                               "rms_noise_per_seed": [x["rms"] for x in noisy],
                                               "chattering_noise_free": nom["chattering"]},
                                              CLAIMS["source"]))
            if nom["diverged"] or any(x["diverged"] for x in noisy):
                tab.notes.append(f"{display[label]} on {b}: diverged")
    tab.notes.append("The tuner never saw the noise: the noisy columns are held-out conditions for the tuned gains.")
    sig = []
    for label in VARIANTS:
        for b in backends:
            rec = results.get(_key(label, b, None))
            if rec is not None:
                sig.append(f"{display[label]} on {b}: {fmt_joints(NOISE_LEVEL * input_rms(rec, ACTIVE))}")
    tab.notes.append("noise σ per joint 1/2/3 (N·m; 0.4 × the RMS torque of each controller's own noise-free run, "
                     "so the controllers see noises of slightly different sizes): " + "; ".join(sig))
    rep.tables.append(tab)

    rep.differences = ["The paper prints no numbers for this comparison; the \"paper\" column gives its claims."]
    b0 = backends[0]
    man, tun, smc = (means.get((v, b0)) for v in VARIANTS)
    if man and tun:
        better = "lower" if tun["ss"] < man["ss"] else "do not lower"
        better_n = "lower" if tun["ss_noise"] < man["ss_noise"] else "do not lower"
        rep.differences.append(
            f"On {BACKEND_LABELS[b0]} the tuned gains {better} the noise-free SS error ({fmt(tun['ss'])} vs "
            f"{fmt(man['ss'])} rad) and {better_n} it with 40% noise ({fmt(tun['ss_noise'])} vs "
            f"{fmt(man['ss_noise'])} rad). The tuner minimises its cost J (ITAE + RMS + effort + chattering, "
            "armbench.baselines.tuning.cost) over the "
            + (f"{fmt(tuned['scenario_seconds'])} s " if "scenario_seconds" in tuned else "")
            + "step with the torque saturated at the drive limits, not the SS error alone and not on our unclipped "
            "5 s runs, so the SS error is a by-product of the tuning, as in the paper, whose cost function is not "
            "given.")
    if man and smc:
        cmp = "lower" if man["ss"] < smc["ss"] else "higher"
        cmp_n = "lower" if man["ss_noise"] < smc["ss_noise"] else "higher"
        claim = ("as the paper claims" if man["ss"] < smc["ss"] and man["ss_noise"] < smc["ss_noise"] else
                 "so the paper's claim holds only " + ("without noise" if man["ss"] < smc["ss"] else
                                                      "with noise" if man["ss_noise"] < smc["ss_noise"] else
                                                      "in neither case"))
        tuned_part = (f" (tuned: {fmt(tun['ss'])} and {fmt(tun['ss_noise'])} rad)" if tun else "")
        rep.differences.append(
            f"Against SMC (the paper's comparison), on {BACKEND_LABELS[b0]}: the fuzzy hybrid controller's SS error "
            f"is {cmp} without noise ({fmt(man['ss'])} vs {fmt(smc['ss'])} rad, manual gains) and {cmp_n} with "
            f"noise ({fmt(man['ss_noise'])} vs {fmt(smc['ss_noise'])} rad){tuned_part}, {claim}. With noise the "
            "noise dominates the SS error of every controller; SMC's switching term K sgn(S) rejects part of it, "
            "at the price of its chattering (last columns).")
    rep.differences += [
        "The paper's \"GDO\" tunes λ and the fuzzy gain updating factor by gradient descent with an unstated cost "
        "and plant (a continuum robot); ours tunes λ, K_D and W (the tuner's defaults for fuzzy-hybrid) by SPSA, "
        "a gradient-descent method with a two-evaluation gradient estimate (fuzzy-hybrid has no differentiable "
        "torch law for the tuner's exact-gradient method), on the PUMA seed model.",
        "40% noise: the paper's reading is unknown (\"40% relative to the input signal amplitude\", \"40% the power "
        "of input signal\"); ours is σ = 0.4 × RMS of the noise-free torque (see the CTC paper's reproduction).",
    ]
    if "error" in tuned:
        rep.not_run.append(f"The GDO-tuned rows: {tuned['error']}. Only the manual gains were run.")
    if "result" in tuned:
        result = tuned["result"]

        def draw(path: Path, result: Any = result) -> None:
            from armbench.baselines.tuning import write_outputs

            write_outputs(result, path.parent)

        rep.plots.append(("tuning/convergence.png", draw))
    rep.plots.append(("step_responses.png", lambda path: _plot(results, budget, path)))
    return rep


def _plot(results: dict[str, Any], budget: Budget, path: Path) -> None:
    plt = pyplot()
    b = budget.backends[0]
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.5), sharex=True)
    for r, seed in enumerate((None, budget.seeds[0])):
        for label in VARIANTS:
            rec = results.get(_key(label, b, seed))
            if rec is None:
                continue
            for j in ACTIVE:
                axes[r, j].plot(rec.t, rec.e[:, j], lw=1, label=label)
        for j in ACTIVE:
            axes[r, j].set_title(f"joint {j + 1} error (rad), " + ("noise-free" if seed is None
                                                                    else f"40% noise, seed {seed}"))
            axes[r, j].grid(alpha=0.3)
            axes[r, j].set_ylim(-0.1, 0.1)
    for j in ACTIVE:
        axes[1, j].set_xlabel("t (s)")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"fuzzy-hybrid paper: fuzzy hybrid manual vs GDO-tuned vs SMC, step, {BACKEND_LABELS[b]} "
                 "(zoom ±0.1 rad)")
    fig.tight_layout()
    save_figure_atomically(fig, path)
    plt.close(fig)


__all__ = ["CLAIMS", "CONTROLLER", "EPISODE_SECONDS", "NAME", "PAPER", "Q_FINAL", "TUNE_ITERATIONS", "VARIANTS",
           "build_report", "load_gains_file", "plan"]
