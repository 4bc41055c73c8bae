"""Running one cell (one episode) or one job of a study, in whatever process the runner puts it.

Every function here is plain: it takes plain data, returns a JSON-able dict and writes its own result file
atomically (:func:`write_json_atomically`), so the runner can run it as a Ray task or in-process alike.

A cell's row (:func:`metrics_row`, one row of results.csv; units in :data:`COLUMNS`): the episode's metrics from
:func:`armbench.core.metrics.summarize` — rms_overall and per-joint rms, max |e|, |steady-state error|,
ITAE, effort, chattering — plus the peak torque ratio, the divergence flag and, for the disturbance observer of
dob-ismc in scenarios whose disturbances are all joint torques, the observer's RMS error against the true
disturbance d = τ_applied − τ_commanded.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from armbench.core.files import write_atomically, write_json_atomically
from armbench.experiments.study.plan import BATCHED_ARMS, BATCHED_SUFFIX, Cell, ReproduceJob, TrainJob, TuneJob

#: results.csv columns besides the identifiers: name -> (unit, meaning). ``_jK`` columns are per joint K (1-based).
COLUMNS: dict[str, tuple[str, str]] = {
    "rms_overall": ("rad", "sqrt(mean over samples and joints of e²), e = q_d − q"),
    "rms_tracking": ("rad", "the same over t ≥ 1 s, after the start transient (armbench.core.metrics)"),
    "rms_jK": ("rad", "sqrt(mean_k e_K²) of joint K"),
    "max_abs": ("rad", "max over samples and joints of |e|"),
    "max_abs_jK": ("rad", "max_k |e_K| of joint K"),
    "steady_state_abs": ("rad", "max over joints of |mean of e over the last 10% of the episode|"),
    "itae": ("rad·s²", "sum over joints of ∫ (t − t0)|e| dt"),
    "effort": ("N²·m²·s", "sum over joints of ∫ τ² dt (commanded torque)"),
    "chattering_rate": ("N·m/s", "mean over joints of Σ|Δτ| / T (the default chattering index)"),
    "chattering_rate_jK": ("N·m/s", "Σ|Δτ_K| / T of joint K"),
    "chattering_hf_fraction": ("1", "mean over joints of the torque power above 20 Hz / total power"),
    "peak_torque_ratio": ("1", "max over samples and joints of |τ| / τ_max (1: at a drive's limit)"),
    "dob_rms": ("N·m", "dob-ismc, torque-only scenarios: mean over joints of sqrt(mean (d̂ − d)²)"),
    "dob_rms_jK": ("N·m", "the same for joint K"),
    "diverged": ("bool", "the env ended the episode by divergence (metrics over the steps before it)"),
    "steps": ("1", "physics steps recorded (1 ms each)"),
    "wall_s": ("s", "wall time of the cell"),
}
#: identifier columns of a row, first in results.csv
ID_COLUMNS = ("robot", "controller", "kind", "base", "model", "algo", "scenario", "seed", "seed_index")


def _save_npz_atomically(path: Path, **arrays: np.ndarray) -> None:
    def write(tmp: Path) -> None:
        with open(tmp, "wb") as fh:  # a file object: np.savez would append ".npz" to a path
            np.savez_compressed(fh, **arrays)

    write_atomically(path, write)


# ------------------------------------------------------------------------------------------------ the metrics
def torque_only(robot: str, scenario: str) -> bool:
    """Whether every disturbance of ``scenario`` is an additive joint torque (then τ_applied − τ is all of it)."""
    from armbench.envs.disturbances import make_disturbances
    from armbench.envs.scenarios import scenario_disturbances

    return all(d.kind == "torque" for d in make_disturbances(scenario_disturbances(robot, scenario)))


def metrics_row(rec: Any, d_hat: np.ndarray | None = None) -> dict[str, Any]:
    """The metric columns (:data:`COLUMNS`) of one :class:`~armbench.core.episodes.EpisodeRecord`.

    A diverged episode is measured over its finite steps (and flagged); ``d_hat`` (T, n): the observer's estimate,
    compared with d = τ_applied − τ.
    """
    from armbench.core.metrics import summarize

    finite = np.all(np.isfinite(rec.q), axis=1) & np.all(np.isfinite(rec.tau), axis=1)
    stop = int(np.argmin(finite)) if not finite.all() else len(finite)
    if stop < 2:
        raise ValueError(f"the episode has {stop} finite step(s); at least 2 are needed for its metrics")
    t, e, tau = rec.t[:stop], rec.e[:stop], rec.tau[:stop]
    kw: dict[str, Any] = {}
    if d_hat is not None:
        kw = dict(d_hat=d_hat[:stop], d=(rec.tau_applied - rec.tau)[:stop])
    m = summarize(t, e, tau, **kw)
    row: dict[str, Any] = {"rms_overall": float(m["rms_overall"])}
    if "rms_tracking" in m:
        row["rms_tracking"] = float(m["rms_tracking"])
    n = e.shape[1]
    for k in range(n):
        row[f"rms_j{k + 1}"] = float(m["rms"][k])
    row["max_abs"] = float(np.max(m["max_abs"]))
    for k in range(n):
        row[f"max_abs_j{k + 1}"] = float(m["max_abs"][k])
    row["steady_state_abs"] = float(np.max(np.abs(m["steady_state"])))
    row["itae"] = float(np.sum(m["itae"]))
    row["effort"] = float(np.sum(m["effort"]))
    row["chattering_rate"] = float(np.mean(m["chattering_rate"]))
    for k in range(n):
        row[f"chattering_rate_j{k + 1}"] = float(m["chattering_rate"][k])
    row["chattering_hf_fraction"] = float(np.mean(m["chattering_hf_fraction"]))
    row["peak_torque_ratio"] = float(np.max(np.abs(tau) / rec.torque_limit))
    if d_hat is not None:
        row["dob_rms"] = float(np.mean(m["dob_rms"]))
        for k in range(n):
            row[f"dob_rms_j{k + 1}"] = float(m["dob_rms"][k])
    row["diverged"] = bool(rec.diverged or stop < len(finite))
    row["steps"] = int(stop)
    return row


# ------------------------------------------------------------------------------------------------- the agents
def describe_run(run: str | Path) -> dict[str, str]:
    """``{"robot", "base", "algo", "model"}`` of an agent run folder; ``ValueError`` if ``run`` is not one."""
    path = Path(run)
    if not path.is_dir():
        raise ValueError(f"--agents: {str(run)!r} is not a folder (give run folders written by `armbench train`)")
    try:
        from armbench.agents import load_agent
    except ImportError as exc:
        raise ValueError(f"--agents needs armbench.agents: {exc}") from None
    try:
        agent = load_agent(path)
    except Exception as exc:  # noqa: BLE001  (any failure to load means: not a usable run)
        raise ValueError(f"--agents: {str(run)!r} is not an agent run: {type(exc).__name__}: {exc}") from None
    cfg = getattr(agent, "config", None) or getattr(agent, "cfg", None)
    info = {k: getattr(cfg, k, None) if cfg is not None and not isinstance(cfg, Mapping) else
            (cfg or {}).get(k) for k in ("robot", "base", "algo")}
    for k in ("robot", "base", "algo"):
        info[k] = info[k] if info[k] is not None else getattr(agent, k, None)
    missing = [k for k, v in info.items() if v is None]
    if missing:
        raise ValueError(f"--agents: run {str(run)!r} does not say its {missing} (no config on the loaded agent)")
    info["model"] = getattr(cfg, "model", "paper") if info["base"] != "none" else "none"
    if getattr(cfg, "backend", None) == "batched":  # the study's name of an agent trained on the batched env
        info["algo"] = f"{info['algo']}{BATCHED_SUFFIX}"
    return {k: str(v) for k, v in info.items()}


@functools.lru_cache(maxsize=8)
def _agent(run: str) -> Any:
    """The agent of run folder ``run`` as its training selected it (``best_model.zip``: never worse than its base
    on nominal on the selection seeds), else its final ``model.zip``."""
    from armbench.agents import load_agent

    best = Path(run) / "best_model.zip"
    return load_agent(best if best.is_file() else run)


@functools.lru_cache(maxsize=16)
def _baseline_env(robot: str, scenario: str, backend: str, control_dt: float) -> Any:
    """One env per (robot, scenario, plant) per worker process: built once, re-reset by every cell."""
    from armbench.envs.scenarios import make_scenario_env

    return make_scenario_env(robot, scenario, backend=backend, control_dt=control_dt)


# -------------------------------------------------------------------------------------------------- one cell
def run_cell(cell: Cell, out: str | Path, gains: Mapping[str, Any] | None = None,
             run: str | None = None) -> dict[str, Any]:
    """Run one cell and write ``out/cells/<key>.json`` (and ``out/traces/<key>.npz`` if ``cell.trace``).

    :param cell: the cell (robot, controller entry, scenario, seed, plant).
    :param gains: the tuned gains (kind "tuned"). :param run: the agent's run folder (kinds "residual", "rl").
    :returns: the row (identifiers + :data:`COLUMNS`).
    """
    from armbench.core.episodes import record_episode

    t0 = time.perf_counter()
    entry = cell.entry
    robot, scenario, seed, kind = cell.robot, cell.scenario, cell.seed, entry.kind
    d_hat = None
    if kind in ("baseline", "tuned"):
        from armbench.baselines import attach_controller, make_controller

        if kind == "tuned" and not gains:
            raise ValueError(f"cell {cell.key}: a tuned controller needs its tuned gains")
        env = _baseline_env(robot, scenario, cell.backend, cell.control_dt)
        ctrl = make_controller(entry.name, env.unwrapped.controller_model(entry.model), **dict(gains or {}))
        attach_controller(ctrl, env)
        observe = "d_hat" in ctrl.signals and torque_only(robot, scenario)
        try:
            rec = record_episode(env, None, seed=seed,
                                 extra=(lambda: {"d_hat": ctrl.d_hat}) if observe else None)
        finally:
            env.unwrapped.set_substep_controller(None)
        d_hat = rec.extra.get("d_hat") if observe else None
    elif kind in ("residual", "rl"):
        if not run:
            raise ValueError(f"cell {cell.key}: an agent cell needs its run folder")
        agent = _agent(str(run))
        env = agent.make_env(scenario=scenario, backend=cell.backend)
        try:
            rec = record_episode(env, agent, seed=seed)
        finally:
            env.close()
    else:
        raise ValueError(f"unknown kind {kind!r}; accepted: baseline, tuned, residual, rl")
    row = {"robot": robot, "controller": entry.label, "kind": kind, "base": entry.base, "model": entry.model,
           "algo": entry.algo or "", "scenario": scenario, "seed": seed, "seed_index": cell.index}
    row.update(metrics_row(rec, d_hat))
    row["wall_s"] = time.perf_counter() - t0
    if cell.trace:
        arrays = dict(t=rec.t, q=rec.q, q_ref=rec.q_ref, tau=rec.tau)
        if d_hat is not None:
            arrays.update(d_hat=d_hat, d=rec.tau_applied - rec.tau)
        _save_npz_atomically(Path(out) / "traces" / f"{cell.key}.npz", **arrays)
    write_json_atomically(Path(out) / "cells" / f"{cell.key}.json", {"row": row, "gains": gains, "run": run})
    return row


# --------------------------------------------------------------------------------------------------- the jobs
def run_tune_job(job: TuneJob, out: str | Path) -> dict[str, Any]:
    """Tune ``job.controller`` on ``job.robot``; write ``out/jobs/<key>.json`` with the tuned gains and the tuner's
    costs (seed vs tuned gains, tuning and held-out seeds, evaluated with the exact controller on the study's
    plant ``job.backend``)."""
    import torch
    from armbench.baselines.tuning import TuneSettings, tune
    from armbench.experiments.study.plan import tuning_scenario

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    settings = TuneSettings(method=job.method, iterations=job.iterations, tune_seeds=job.tune_seeds,
                            held_out_seeds=job.held_out_seeds, plant=job.backend, eval_plant=job.backend,
                            model=job.model, progress=False)
    res = tune(job.controller, tuning_scenario(job.robot), settings)
    result = {"key": job.key, "robot": job.robot, "controller": job.controller, "method": job.method,
              "task": res.task.name, "description": res.task.description,
              "gains": res.tuned_gains, "seed_gains": res.seed_gains,
              "cost": {f"{w}/{s}": res.cost(w, s) for w in ("seed", "tuned") for s in ("tune", "held_out")},
              "tune_seeds": list(res.tune_seeds), "held_out_seeds": list(res.held_out_seeds),
              "eval_plant": res.eval_plant, "iterations": job.iterations,
              "tuner_model": job.model,
              "wall_s": time.perf_counter() - t0}
    write_json_atomically(Path(out) / "jobs" / f"{job.key}.json", result)
    return result


def train_config(job: TrainJob) -> Any:
    """The :class:`~armbench.agents.TrainConfig` of ``job``. An algorithm named ``<algo>-batched`` (e.g.
    ``ppo-batched``) trains on the native batched env instead of the study's plant: ``BATCHED_ARMS`` arms, its
    default mixture (nominal|constant|uncertainty), the agents profile's ``<algo>-batched`` budget and the
    ``log-relative`` reward (docs/agents.md); the study still evaluates it on its own plant."""
    from armbench.agents import TrainConfig

    tr = job.train
    if job.algo.endswith(BATCHED_SUFFIX):
        return TrainConfig(robot=job.robot, base=job.base, algo=job.algo.removesuffix(BATCHED_SUFFIX),
                           backend="batched", n_envs=BATCHED_ARMS, seed=tr.seed, profile=tr.profile,
                           reward="log-relative")
    return TrainConfig(robot=job.robot, base=job.base, algo=job.algo, scenario=tr.scenario, timesteps=tr.timesteps,
                       seed=tr.seed, n_envs=tr.n_envs, profile=tr.profile, backend=job.backend, gains=None,
                       alpha=None)


def run_train_job(job: TrainJob, out: str | Path) -> dict[str, Any]:
    """Train the agent of ``job`` (resumable: ``armbench.agents.train(..., resume=True)``; :func:`train_config`)
    into ``out/agents/<key>/`` and write ``out/jobs/<key>.json`` with its run folder."""
    import torch
    from armbench.agents import train

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    cfg = train_config(job)
    run_dir = train(cfg, out=Path(out) / "agents" / job.key, resume=True, progress=False)
    result = {"key": job.key, "robot": job.robot, "base": job.base, "algo": job.algo,
              "scenario": cfg.scenario, "timesteps": cfg.timesteps, "run": str(run_dir),
              "wall_s": time.perf_counter() - t0}
    write_json_atomically(Path(out) / "jobs" / f"{job.key}.json", result)
    return result


def run_reproduce_job(job: ReproduceJob, out: str | Path) -> dict[str, Any]:
    """Run every paper reproduction at ``job.budget`` into ``out/reproduce/`` and write ``out/jobs/<key>.json``."""
    from armbench.experiments.reproduce import NAMES, TINY, run_reproductions
    from armbench.experiments.reproduce.common import FULL

    t0 = time.perf_counter()
    budget = TINY if job.budget == "tiny" else FULL
    root = Path(out) / "reproduce"
    written = run_reproductions(list(NAMES), out_root=root, budget=budget, progress=False, echo=None,
                                command="armbench reproduce {name}" + (" --tiny" if job.budget == "tiny" else ""))
    result = {"key": job.key, "budget": job.budget, "root": str(root),
              "reports": {n: str(p.get("report", root / n / "report.md")) for n, p in written.items()},
              "wall_s": time.perf_counter() - t0}
    write_json_atomically(Path(out) / "jobs" / f"{job.key}.json", result)
    return result


__all__ = ["COLUMNS", "ID_COLUMNS", "describe_run", "metrics_row", "run_cell", "run_reproduce_job", "run_train_job",
           "run_tune_job", "torque_only"]
