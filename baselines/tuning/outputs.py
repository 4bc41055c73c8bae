"""The outputs of a tuning run: its YAML document (:func:`result_document`) and the files ``armbench tune``
writes (:func:`write_outputs`: ``gains.yaml`` and ``convergence.png``).

The document's ``gains`` load as they are (``make_controller(doc["controller"], model, **doc["gains"])``);
``task`` and ``settings`` rebuild the run's inputs (``TuningTask(**doc["task"])``,
``TuneSettings.from_dict(doc["settings"])``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from armbench.baselines.tuning.rollout import EnvEvaluation
from armbench.baselines.tuning.space import GainSpace
from armbench.baselines.tuning.tuner import TuneResult
from armbench.core import metrics
from armbench.core.files import save_figure_atomically, to_plain, write_text_atomically


def result_document(result: TuneResult) -> dict[str, Any]:
    """The YAML document of a tuning run (plain data; module docstring)."""

    def summary(ev: EnvEvaluation) -> dict[str, float]:
        rms = [metrics.rms_error_overall(r["e"]) for r in ev.records]
        chat = [float(np.mean(metrics.chattering_rate(r["t"], r["tau"]))) for r in ev.records]
        itae = [float(np.mean(metrics.itae(r["t"], r["e"]))) for r in ev.records]
        eff = [float(np.mean(metrics.effort(r["t"], r["tau"]))) for r in ev.records]
        return {"cost_mean": ev.mean, "cost_per_seed": [float(c) for c in ev.cost],
                "rms_error_rad": float(np.mean(rms)), "itae_rad_s2": float(np.mean(itae)),
                "effort_N2m2s": float(np.mean(eff)), "chattering_rate_Nm_per_s": float(np.mean(chat)),
                "terms": {k: float(np.mean(v)) for k, v in ev.terms.items()},
                "diverged": int(np.sum(ev.diverged))}

    r = result
    return {
        "robot": r.task.robot,
        "controller": r.controller,
        "gains": {**{k: to_plain(v) for k, v in r.fixed.items()}, **r.tuned_gains},
        "tuned": list(r.space.names),
        "seed_gains": r.seed_gains,
        "method": r.settings.method,
        "method_settings": r.method_settings,
        "settings": r.settings.to_dict(),
        "task": r.task.to_dict(),
        "seeds": {"tune": list(r.tune_seeds), "held_out": list(r.held_out_seeds)},
        "bounds": {"bound_factor": r.space.bound_factor, "per_joint": r.space.per_joint,
                   "low": r.space.as_plain(r.space.lo), "high": r.space.as_plain(r.space.hi)},
        "cost": {
            "weights": r.settings.weights.to_dict(),
            "plant": r.eval_plant,
            "seed_gains": {"tune": r.cost("seed", "tune"), "held_out": r.cost("seed", "held_out")},
            "tuned_gains": {"tune": r.cost("tuned", "tune"), "held_out": r.cost("tuned", "held_out")},
            "reduction_percent": {"tune": r.reduction("tune"), "held_out": r.reduction("held_out")},
        },
        "metrics": {k.replace("/", "_"): summary(v) for k, v in r.evaluations.items()},
        "tuning_seconds": r.seconds,
        "history": [{k: v for k, v in h.items()} for h in r.history],
    }


def write_outputs(result: TuneResult, out: str | Path) -> dict[str, Path]:
    """Write ``gains.yaml`` (the tuned gains, loadable as ``make_controller(name, model, **doc["gains"])``, with
    the costs before/after and the seeds) and ``convergence.png`` into ``out`` (created), each atomically."""
    import yaml

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    doc = result_document(result)
    header = (f"# armbench tune: {result.controller} on {result.task.name} ({result.task.robot}) by "
              f"{result.settings.method}\n"
              f"# cost = mean over seeds of J (armbench.baselines.tuning.cost), exact controller on the "
              f"{result.eval_plant} plant\n")
    yaml_path = out / "gains.yaml"
    write_text_atomically(yaml_path, header + yaml.safe_dump(to_plain(doc), sort_keys=False, allow_unicode=True))
    png_path = out / "convergence.png"
    _plot(result, png_path)
    return {"yaml": yaml_path, "png": png_path}


def _plot(result: TuneResult, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    hist = result.history
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    its = [h["iteration"] for h in hist]
    if result.settings.method == "gd":
        surrogate = result.method_settings.get("surrogate_used", False)
        label = "cost (torch rollout, Euler" + (", tanh(S/ε) for sign)" if surrogate else ")")
        ax1.plot(its, [h["cost"] for h in hist], "o-", ms=3, label=label)
        if surrogate:
            ax1.plot(its, [h["exact_cost"] for h in hist], "s-", ms=3, label="cost with the exact sign (selects)")
    elif result.settings.method == "pso":
        ax1.plot(its, [h["best"] for h in hist], "o-", ms=3, label="swarm best")
        ax1.plot(its, [h["mean"] for h in hist], ".-", alpha=0.6, label="swarm mean")
    else:
        ax1.plot(its, [h["estimate"] for h in hist], ".-", label="cost estimate (mean of the two evaluations)")
    ax1.axhline(result.cost("seed", "tune"), color="k", ls="--", lw=1, label="seed gains (exact, tuning seeds)")
    ax1.axhline(result.cost("tuned", "tune"), color="g", ls="--", lw=1, label="tuned gains (exact, tuning seeds)")
    ax1.axhline(result.cost("tuned", "held_out"), color="g", ls=":", lw=1, label="tuned gains (held-out seeds)")
    ax1.set_xlabel("iteration")
    ax1.set_ylabel("cost J (mean over seeds)")
    ax1.set_yscale("log")
    ax1.set_title(f"{result.controller} on {result.task.name}: {result.settings.method}")
    ax1.legend(fontsize=7)
    xs = [h.get("x") for h in hist]
    if all(x is not None for x in xs) and xs:
        arr = np.exp(np.array(xs, dtype=np.float64))
        labels = _x_labels(result.space)
        for j in range(arr.shape[1]):
            ax2.plot(its, arr[:, j], label=labels[j])
        ax2.set_yscale("log")
        ax2.set_ylabel("gain / seed gain")
        ax2.set_xlabel("iteration")
        ax2.set_title({"gd": "gains per iteration", "pso": "gains of the swarm's best",
                       "spsa": "gains per iteration"}[result.settings.method])
        ax2.legend(fontsize=7, ncol=2)
    else:
        ax2.set_axis_off()
    fig.tight_layout()
    try:
        save_figure_atomically(fig, path)
    finally:
        plt.close(fig)


def _x_labels(space: GainSpace) -> list[str]:
    if space.per_joint:
        return [f"{k}[{j + 1}]" for k in space.names for j in range(space.n_dof)]
    return list(space.names)



__all__ = ["result_document", "write_outputs"]
