"""Evaluation of a trained agent against its base controller alone, on the same held-out seeds.

:func:`evaluate` runs ``episodes`` episodes (seeds ``seed_start, seed_start + 1, …``; default from
:data:`~armbench.core.seeds.EVALUATE_SEED_START` = 95 000, held out from training and from best-model
selection) of the agent and of its base alone (the same controller and gains as the env's torque hook with no
residual; nothing for pure RL), records every physics step (:func:`armbench.core.episodes.record_episode`)
and summarises each run with :func:`armbench.core.metrics.summarize`. :func:`metrics_table` prints mean and
95% CI (Student t over episodes) and the paired relative reduction of the agent versus the base;
:func:`plot_episode` draws tracking and torque of one seed.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from armbench.core.seeds import EVALUATE_SEED_START

#: the table's rows: (label, unit, reducer of summarize's dict to one number per episode)
TABLE_METRICS: tuple[tuple[str, str, Any], ...] = (
    ("RMS error (all joints)", "rad", lambda m, r: float(m["rms_overall"])),
    ("max abs(e) (worst joint)", "rad", lambda m, r: float(np.max(m["max_abs"]))),
    ("steady-state abs(e) (worst joint, last 10%)", "rad", lambda m, r: float(np.max(np.abs(m["steady_state"])))),
    ("effort ∫τ² dt (sum of joints)", "N²·m²·s", lambda m, r: float(np.sum(m["effort"]))),
    ("chattering Σ abs(Δτ)/T (sum of joints)", "N·m/s", lambda m, r: float(np.sum(m["chattering_rate"]))),
    ("peak abs(τ)/τ_max", "1", lambda m, r: r.peak_torque_ratio()),
)


def mean_ci95(x: Sequence[float]) -> tuple[float, float]:
    """(mean, half-width of the 95% CI of the mean, Student t with n − 1 dof); half-width 0 if n = 1."""
    from scipy import stats

    x = np.asarray(x, dtype=np.float64)
    if x.size == 0 or not np.all(np.isfinite(x)):
        raise ValueError(f"need at least one finite value, got {x.tolist()}")
    if x.size == 1:
        return float(x[0]), 0.0
    half = float(stats.t.ppf(0.975, x.size - 1) * np.std(x, ddof=1) / np.sqrt(x.size))
    return float(np.mean(x)), half


def paired_reduction(agent: Sequence[float], base: Sequence[float]) -> tuple[float, float]:
    """Mean and 95% CI half-width of the per-seed relative reduction 1 − agent_i / base_i (fraction; > 0: better)."""
    a, b = np.asarray(agent, dtype=np.float64), np.asarray(base, dtype=np.float64)
    if a.shape != b.shape or np.any(b <= 0):
        raise ValueError(f"paired values need equal shapes and positive base values, got {a.shape}, {b.tolist()}")
    return mean_ci95(1.0 - a / b)


@dataclasses.dataclass
class Evaluation:
    """Per-episode results. ``records``/``metrics``: {"agent": [...], "base": [...]} (no "base" for pure RL)."""

    seeds: list[int]
    scenario: str
    backend: str
    records: dict[str, list[Any]]
    metrics: dict[str, list[dict[str, Any]]]
    description: dict[str, str]

    def values(self, who: str, row: int = 0) -> np.ndarray:
        """Per-episode values of table row ``row`` (default: RMS error) for ``who`` ("agent" or "base")."""
        reduce = TABLE_METRICS[row][2]
        return np.array([reduce(m, r) for m, r in zip(self.metrics[who], self.records[who], strict=True)])


def base_env(agent: Any, scenario: str, backend: str) -> Any:
    """The scenario env with the agent's base controller (same gains and model) as its sub-step controller and no
    residual."""
    from armbench.baselines import attach_controller, make_controller
    from armbench.envs.scenarios import make_scenario_env

    cfg = agent.config
    env = make_scenario_env(cfg.robot, scenario, backend=backend, control_dt=cfg.control_dt)
    model = env.unwrapped.controller_model(cfg.model)
    attach_controller(make_controller(cfg.base, model, **dict(cfg.gains or {})), env)
    return env


def evaluate(agent: Any, scenario: str | None = None, episodes: int = 20, seed_start: int = EVALUATE_SEED_START,
             backend: str | None = None, progress: bool = False) -> Evaluation:
    """Run the agent and its base alone on seeds ``seed_start … seed_start + episodes − 1`` (module docstring)."""
    from armbench.core.episodes import record_episode
    from armbench.core.metrics import summarize

    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 2:
        raise ValueError(f"episodes must be an integer >= 2 (a 95% confidence interval needs two), got {episodes!r}")
    cfg = agent.config
    scenario = scenario or cfg.scenario
    backend = backend or cfg.backend
    seeds = list(range(int(seed_start), int(seed_start) + episodes))
    envs = {"agent": agent.make_env(scenario=scenario, backend=backend)}
    policies: dict[str, Any] = {"agent": agent}
    desc = {"agent": f"{cfg.algo.upper()} residual on {cfg.base}" if cfg.base != "none" else
            f"pure {cfg.algo.upper()}"}
    if cfg.base != "none":
        envs["base"], policies["base"] = base_env(agent, scenario, backend), None
        desc["base"] = f"{cfg.base} alone"
    records: dict[str, list[Any]] = {k: [] for k in envs}
    metrics: dict[str, list[dict[str, Any]]] = {k: [] for k in envs}
    iterator = seeds
    if progress:
        from tqdm import tqdm

        iterator = tqdm(seeds, desc="evaluate", unit="episode")
    try:
        for seed in iterator:
            for who, env in envs.items():
                rec = record_episode(env, policies[who], seed=seed)
                records[who].append(rec)
                metrics[who].append(summarize(rec.t, rec.e, rec.tau))
    finally:
        for env in envs.values():
            env.close()
    return Evaluation(seeds, scenario, backend, records, metrics, desc)


def metrics_table(ev: Evaluation) -> str:
    """A markdown table: each metric's mean ± 95% CI for the agent and the base, and the paired reduction."""
    has_base = "base" in ev.metrics
    head = f"| metric | unit | {ev.description['agent']} |"
    sep = "|---|---|---|"
    if has_base:
        head += f" {ev.description['base']} | reduction vs base (paired) |"
        sep += "---|---|"
    lines = [head, sep]
    for i, (label, unit, _) in enumerate(TABLE_METRICS):
        a = ev.values("agent", i)
        m, h = mean_ci95(a)
        row = f"| {label} | {unit} | {m:.4g} ± {h:.2g} |"
        if has_base:
            b = ev.values("base", i)
            mb, hb = mean_ci95(b)
            red = paired_reduction(a, b) if np.all(b > 0) else None
            red_s = f"{100 * red[0]:+.1f}% ± {100 * red[1]:.1f}%" if red else "n/a (base value 0)"
            row += f" {mb:.4g} ± {hb:.2g} | {red_s} |"
        lines.append(row)
    div = {who: sum(r.diverged for r in recs) for who, recs in ev.records.items()}
    lines.append(f"| diverged episodes | count | {div['agent']} |" + (f" {div['base']} | |" if has_base else ""))
    return "\n".join(lines)


def plot_episode(ev: Evaluation, path: str | Path, index: int = 0) -> Path:
    """PNG of episode ``index``: q vs q_ref per joint (agent and base) and the commanded torques."""
    from armbench.core.files import pyplot, save_figure_atomically

    plt = pyplot()
    who_list = list(ev.records)
    rec0 = ev.records["agent"][index]
    n = rec0.q.shape[1]
    fig, axes = plt.subplots(2, n, figsize=(3.0 * n, 5.5), sharex=True)
    styles = {"agent": dict(color="C0"), "base": dict(color="C1", linestyle="--")}
    for j in range(n):
        ax_q, ax_t = axes[0, j], axes[1, j]
        ax_q.plot(rec0.t, rec0.q_ref[:, j], color="k", lw=0.8, label="reference")
        for who in who_list:
            rec = ev.records[who][index]
            ax_q.plot(rec.t, rec.q[:, j], lw=1.0, label=ev.description[who], **styles[who])
            ax_t.plot(rec.t, rec.tau[:, j], lw=0.8, label=ev.description[who], **styles[who])
        ax_q.set_title(f"joint {j + 1}")
        ax_t.set_xlabel("t (s)")
    axes[0, 0].set_ylabel("q (rad)")
    axes[1, 0].set_ylabel("commanded τ (N·m)")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"{ev.scenario}, {ev.backend}, seed {ev.seeds[index]}")
    fig.tight_layout()
    path = Path(path)
    save_figure_atomically(fig, path)
    plt.close(fig)
    return path


__all__ = ["TABLE_METRICS", "Evaluation", "base_env", "evaluate", "mean_ci95", "metrics_table", "paired_reduction",
           "plot_episode"]
