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
from armbench.core.seeds import AGENT_EVAL_SEEDS, EVALUATE_SEED_START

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
    #: the scenario of each episode (the drawn part when ``scenario`` is a mixture)
    scenarios: list[str] = dataclasses.field(default_factory=list)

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
    """Run the agent and its base alone on seeds ``seed_start … seed_start + episodes − 1`` (module docstring).

    ``scenario``: default the training one; a mixture ``"a|b|c"`` runs each seed on the part it draws
    (:func:`armbench.agents.config.draw_scenario`, as in training; :attr:`Evaluation.scenarios` lists them)."""
    from armbench.agents.config import draw_scenario
    from armbench.core.episodes import record_episode
    from armbench.core.metrics import summarize

    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 2:
        raise ValueError(f"episodes must be an integer >= 2 (a 95% confidence interval needs two), got {episodes!r}")
    cfg = agent.config
    scenario = scenario or cfg.scenario
    backend = backend or cfg.backend
    seeds = list(range(int(seed_start), int(seed_start) + episodes))
    parts = [draw_scenario(scenario, s) for s in seeds]
    whos = ["agent", *(["base"] if cfg.base != "none" else [])]
    policies: dict[str, Any] = {"agent": agent, "base": None}
    desc = {"agent": f"{cfg.algo.upper()} residual on {cfg.base}" if cfg.base != "none" else
            f"pure {cfg.algo.upper()}"}
    if cfg.base != "none":
        desc["base"] = f"{cfg.base} alone"
    envs: dict[tuple[str, str], Any] = {}

    def env_of(who: str, part: str) -> Any:
        if (who, part) not in envs:
            envs[who, part] = (agent.make_env(scenario=part, backend=backend) if who == "agent"
                               else base_env(agent, part, backend))
        return envs[who, part]

    records: dict[str, list[Any]] = {k: [] for k in whos}
    metrics: dict[str, list[dict[str, Any]]] = {k: [] for k in whos}
    iterator: Any = list(zip(seeds, parts, strict=True))
    if progress:
        from tqdm import tqdm

        iterator = tqdm(iterator, desc="evaluate", unit="episode")
    try:
        for seed, part in iterator:
            for who in whos:
                rec = record_episode(env_of(who, part), policies[who], seed=seed)
                records[who].append(rec)
                metrics[who].append(summarize(rec.t, rec.e, rec.tau))
    finally:
        for env in envs.values():
            env.close()
    return Evaluation(seeds, scenario, backend, records, metrics, desc, parts)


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


# -- best-model selection --------------------------------------------------------------------------------------
@dataclasses.dataclass
class SelectionResult:
    """One selection evaluation: per-episode ``scores`` (log(RMS_base / RMS_agent); pure RL: −log(RMS_agent / 1
    rad); > 0: better than the base), episode ``lengths`` (agent steps), the candidate's RMS on nominal over its
    base's (``nan`` for pure RL) and whether it may become the best (``accepted``)."""

    scores: list[float]
    lengths: list[int]
    nominal_ratio: float
    accepted: bool

    @property
    def score(self) -> float:
        """The mean score (the selection criterion)."""
        return float(np.mean(self.scores))


def rms_with_divergence(total: Any, steps: Any, diverged: Any, episode_steps: int, joints: int) -> Any:
    """The RMS tracking error, rad, of episodes whose squared errors summed to ``total`` (rad²) over ``steps`` agent
    steps and ``joints`` joints, a ``diverged`` episode's remaining steps counted at
    :data:`~armbench.agents.residual.DIVERGED_ERROR` on every joint; scalars or arrays (one per episode)."""
    from armbench.agents.residual import DIVERGED_ERROR

    total = total + np.where(diverged, (episode_steps - steps) * joints * DIVERGED_ERROR**2, 0.0)
    return np.sqrt(total / (np.maximum(episode_steps, steps) * joints))


def episode_rms(env: Any, act: Any, seed: int) -> tuple[float, int, bool]:
    """(RMS of the true tracking error over the agent steps and active joints, rad; steps; diverged) of one episode
    of ``env`` reset with ``seed`` under ``act(obs) -> action`` (``None``: action 0, the base alone). A diverged
    episode's remaining steps count at :data:`~armbench.agents.residual.DIVERGED_ERROR` on every joint
    (:func:`rms_with_divergence`)."""
    inner = env.unwrapped
    active = np.asarray(inner.active)
    obs, _ = env.reset(seed=int(seed))
    zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
    total, steps, diverged = 0.0, 0, False
    while True:
        obs, _, terminated, truncated, info = env.step(zero if act is None else act(obs))
        e = np.asarray(info["tracking_error"])[active]
        total += float(e @ e)
        steps += 1
        if terminated or truncated:
            diverged = bool(info.get("diverged", False))
            break
    return float(rms_with_divergence(total, steps, diverged, inner.episode_steps, active.size)), steps, diverged


class Selection:
    """The best-model selection of a training run, on seeds held out from training (default
    :data:`~armbench.core.seeds.AGENT_EVAL_SEEDS`).

    Each seed runs the scenario the run's training mixture draws for it
    (:func:`~armbench.agents.config.draw_scenario`), once with the candidate and once with its base alone (action
    0, which is exactly the base), so the comparison is paired; with a base, nominal runs too. A candidate is
    ``accepted`` only if its RMS on nominal is not above its base's and it diverges on no more seeds than the base.
    The base's results are computed once.

    :param cfg: the run's :class:`~armbench.agents.TrainConfig`. :param seeds: the selection seeds.
    :param env_overrides: ``TrackingEnv`` options (e.g. ``episode_seconds`` for a short test).
    """

    def __init__(self, cfg: Any, seeds: Sequence[int] = AGENT_EVAL_SEEDS, **env_overrides: Any):
        from armbench.agents.config import draw_scenario

        self.cfg, self.seeds = cfg, [int(s) for s in seeds]
        self.has_base = cfg.base != "none"
        self.episodes = [(draw_scenario(cfg.scenario, s), s) for s in self.seeds]
        self._overrides = env_overrides
        self._envs: dict[str, Any] = {}
        self._base: tuple[list[tuple[float, int, bool]], float] | None = None

    def _env(self, scenario: str) -> Any:
        from armbench.agents.training import make_env

        if scenario not in self._envs:
            self._envs[scenario] = make_env(self.cfg, scenario=scenario, **self._overrides)
        return self._envs[scenario]

    def _runs(self, act: Any) -> tuple[list[tuple[float, int, bool]], float]:
        runs = [episode_rms(self._env(sc), act, seed) for sc, seed in self.episodes]
        nominal = episode_rms(self._env("nominal"), act, self.seeds[0])[0] if self.has_base else float("nan")
        return runs, nominal

    def evaluate(self, act: Any) -> SelectionResult:
        """Score the policy ``act(obs) -> action`` (deterministic) against the base."""
        runs, nominal = self._runs(act)
        tiny = 1e-12  # an RMS of exactly 0 (never seen) would make the log ratio infinite
        if not self.has_base:
            return SelectionResult([-float(np.log(max(r, tiny))) for r, _, _ in runs], [n for _, n, _ in runs],
                                   float("nan"), True)
        if self._base is None:
            self._base = self._runs(None)
        base_runs, base_nominal = self._base
        scores = [float(np.log(max(b[0], tiny) / max(r[0], tiny))) for r, b in zip(runs, base_runs, strict=True)]
        ratio = max(nominal, tiny) / max(base_nominal, tiny)
        diverged, base_diverged = sum(r[2] for r in runs), sum(b[2] for b in base_runs)
        return SelectionResult(scores, [n for _, n, _ in runs], float(ratio), bool(ratio <= 1.0 and
                                                                                   diverged <= base_diverged))

    def close(self) -> None:
        for env in self._envs.values():
            env.close()
        self._envs.clear()


__all__ = ["TABLE_METRICS", "Evaluation", "base_env", "evaluate", "mean_ci95", "metrics_table", "paired_reduction",
           "plot_episode", "Selection", "SelectionResult", "episode_rms", "rms_with_divergence"]
