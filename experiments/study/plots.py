"""The study's plots (PNG, matplotlib Agg, saved atomically), one set per robot:

- ``rms_<robot>.png``: mean RMS error with 95% CI bars, one panel per scenario, one bar per controller (log scale);
- ``scatter_<robot>.png``: accuracy against chattering: mean RMS error vs mean chattering rate, one point per
  controller × scenario (log-log; lower-left is better on both);
- ``tracking_<robot>.png``: representative cells (the robot's best controller, pd, ctc-pd and the agents, on the
  first seed of ``realistic`` if traced, else of the first trace scenario): joint 2's position and reference,
  the error norm ‖e‖ and joint 2's torque;
- ``dob_<robot>.png``: dob-ismc's observer estimate d̂ against the true disturbance d = τ_applied − τ (joints 1-3)
  on the first trace scenario whose disturbances are all joint torques.

The time series come from ``traces/<key>.npz`` (the first seed of the profile's ``trace_scenarios``); plots whose
traces are missing (e.g. a report rebuilt from a CSV alone) are skipped.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from armbench.experiments.study.report import best_per_robot, group, order_of, stat

_KIND_MARKERS = {"baseline": "o", "tuned": "s", "residual": "^", "rl": "v"}


def _plt() -> Any:
    from armbench.core.files import pyplot

    return pyplot()


def _save(fig: Any, path: Path) -> None:
    from armbench.core.files import save_figure_atomically

    save_figure_atomically(fig, path)
    _plt().close(fig)


def _colors(labels: Sequence[str]) -> dict[str, Any]:
    cmap = _plt().get_cmap("tab20")
    return {c: cmap(i % 20) for i, c in enumerate(labels)}


def plot_rms(rows: Sequence[Mapping[str, Any]], robot: str, path: Path) -> None:
    plt = _plt()
    g = group(rows)
    rrows = [r for r in rows if r["robot"] == robot]
    scen, ctrls = order_of(rrows, "scenario"), order_of(rrows, "controller")
    colors = _colors(ctrls)
    ncol = min(4, len(scen))
    nrow = int(np.ceil(len(scen) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.6 * ncol, 3.2 * nrow), squeeze=False, sharey=True)
    for ax, s in zip(axes.ravel(), scen, strict=False):
        for i, c in enumerate(ctrls):
            st = stat(g.get((robot, s, c), []), "rms_overall")
            if st is None:
                continue
            m, h = st[0] * 1e3, (st[1] * 1e3 if np.isfinite(st[1]) else 0.0)
            ax.bar(i, m, color=colors[c], yerr=[[min(h, 0.999 * m)], [h]], capsize=2, label=c)
        ax.set_yscale("log")
        ax.set_title(s, fontsize=9)
        ax.set_xticks(range(len(ctrls)), ctrls, rotation=90, fontsize=6)
    for ax in axes.ravel()[len(scen):]:
        ax.axis("off")
    for ax in axes[:, 0]:
        ax.set_ylabel("RMS e (mrad), 95% CI")
    fig.suptitle(f"{robot}: RMS tracking error per scenario")
    fig.tight_layout()
    _save(fig, path)


def plot_scatter(rows: Sequence[Mapping[str, Any]], robot: str, path: Path) -> None:
    plt = _plt()
    g = group(rows)
    rrows = [r for r in rows if r["robot"] == robot]
    ctrls = order_of(rrows, "controller")
    colors = _colors(ctrls)
    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    for c in ctrls:
        kind = next(r for r in rrows if r["controller"] == c).get("kind", "baseline")
        xs, ys = [], []
        for s in order_of(rrows, "scenario"):
            cells = g.get((robot, s, c))
            if cells:
                xs.append(max(float(np.mean([r["chattering_rate"] for r in cells])), 1e-9))
                ys.append(float(np.mean([r["rms_overall"] for r in cells])) * 1e3)
        ax.scatter(xs, ys, color=colors[c], marker=_KIND_MARKERS.get(kind, "o"), label=c, s=28)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("chattering rate Σ|Δτ|/T, mean over joints (N·m/s)")
    ax.set_ylabel("RMS e (mrad)")
    ax.set_title(f"{robot}: accuracy vs chattering (one point per controller × scenario)")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    _save(fig, path)


def _trace(out: Path, robot: str, label: str, scenario: str, seed: int) -> dict[str, np.ndarray] | None:
    from armbench.experiments.study.plan import safe_key

    p = out / "traces" / f"{safe_key(f'{robot}__{label}__{scenario}__{seed}')}.npz"
    if not p.is_file():
        return None
    with np.load(p) as z:
        return {k: z[k] for k in z.files}


def _trace_scenarios(out: Path, rows: Sequence[Mapping[str, Any]], robot: str) -> list[tuple[str, int]]:
    """(scenario, seed) of the robot's trace files, in scenario order."""
    seen = []
    for r in rows:
        if r["robot"] == robot and r.get("seed_index") == 0 and (r["scenario"], r["seed"]) not in seen:
            if _trace(out, robot, r["controller"], r["scenario"], r["seed"]) is not None:
                seen.append((r["scenario"], r["seed"]))
    return seen


def plot_tracking(rows: Sequence[Mapping[str, Any]], robot: str, out: Path, path: Path) -> bool:
    """Representative cells' time series; ``False`` (nothing drawn) without traces."""
    scen = _trace_scenarios(out, rows, robot)
    if not scen:
        return False
    scenario, seed = next(((s, k) for s, k in scen if s == "realistic"), scen[0])
    best = best_per_robot(rows).get(robot, {}).get("controller")
    labels = order_of([r for r in rows if r["robot"] == robot], "controller")
    chosen = [c for c in [best, "pd", "ctc-pd"] + [c for c in labels if "+" in c or c in ("sac", "td3", "ppo")]
              if c in labels]
    chosen = list(dict.fromkeys(chosen))[:6]
    traces = {c: _trace(out, robot, c, scenario, seed) for c in chosen}
    traces = {c: t for c, t in traces.items() if t is not None}
    if not traces:
        return False
    plt = _plt()
    j = 1  # joint 2: the most loaded joint of both arms
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    first = next(iter(traces.values()))
    axes[0].plot(first["t"], first["q_ref"][:, j], "k--", lw=1.2, label="reference")
    for c, tr in traces.items():
        axes[0].plot(tr["t"], tr["q"][:, j], lw=1, label=c)
        axes[1].semilogy(tr["t"], np.maximum(np.linalg.norm(tr["q_ref"] - tr["q"], axis=1), 1e-9), lw=1, label=c)
        axes[2].plot(tr["t"], tr["tau"][:, j], lw=0.7, label=c)
    axes[0].set_ylabel("q₂ (rad)")
    axes[1].set_ylabel("‖e‖ (rad)")
    axes[2].set_ylabel("τ₂ (N·m)")
    axes[2].set_xlabel("t (s)")
    axes[0].legend(fontsize=7, ncol=3)
    fig.suptitle(f"{robot}, scenario {scenario}, seed {seed}: tracking, error and torque")
    fig.tight_layout()
    _save(fig, path)
    return True


def plot_dob(rows: Sequence[Mapping[str, Any]], robot: str, out: Path, path: Path) -> bool:
    """dob-ismc's estimate vs the true disturbance; ``False`` without a DOB trace."""
    for scenario, seed in _trace_scenarios(out, rows, robot):
        for label in ("dob-ismc", "dob-ismc:tuned"):
            tr = _trace(out, robot, label, scenario, seed)
            if tr is None or "d_hat" not in tr:
                continue
            plt = _plt()
            fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
            for j, ax in enumerate(axes):
                ax.plot(tr["t"], tr["d"][:, j], "k", lw=1, label="true d = τ_applied − τ")
                ax.plot(tr["t"], tr["d_hat"][:, j], "C1", lw=1, label="observer d̂")
                ax.set_ylabel(f"joint {j + 1} (N·m)")
            axes[0].legend(fontsize=8)
            axes[-1].set_xlabel("t (s)")
            fig.suptitle(f"{robot}, {label}, scenario {scenario}, seed {seed}: disturbance estimate")
            fig.tight_layout()
            _save(fig, path)
            return True
    return False


def draw_all(rows: Sequence[Mapping[str, Any]], out: str | Path) -> dict[str, str]:
    """Every plot of every robot into ``out``; returns ``{"<plot>_<robot>": file name}`` of those drawn."""
    out = Path(out)
    drawn: dict[str, str] = {}
    for robot in order_of(rows, "robot"):
        for key, fn in (("rms", plot_rms), ("scatter", plot_scatter)):
            name = f"{key}_{robot}.png"
            fn(rows, robot, out / name)
            drawn[f"{key}_{robot}"] = name
        for key, fn in (("tracking", plot_tracking), ("dob", plot_dob)):
            name = f"{key}_{robot}.png"
            if fn(rows, robot, out, out / name):
                drawn[f"{key}_{robot}"] = name
    return drawn


__all__ = ["draw_all", "plot_dob", "plot_rms", "plot_scatter", "plot_tracking"]
