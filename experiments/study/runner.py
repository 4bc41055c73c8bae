"""Running a study's plan: every job and cell as a Ray task, results written atomically, finished work skipped.

Layout of the run folder ``out``:

- ``plan.json``: the profile (after the command's overrides) and the controllers;
- ``jobs/<key>.json``: a finished tuning, training or reproduction job (tuned gains, agent run folder, ...);
- ``agents/<key>/``: the agents the study trained (``armbench.agents.train``, resumable);
- ``cells/<key>.json``: a finished cell (its results row); ``traces/<key>.npz``: the time series of trace cells;
- ``results.csv``, ``report.md``, ``best.json``, ``*.png``: assembled by :mod:`~armbench.experiments.study.report`.

A rerun with the same ``out`` reads what exists and submits only the missing jobs and cells, so an interrupted
study loses at most the cells that were running. Cells depend on their jobs through Ray object references (a
tuned controller's cells wait for its tuning, an agent's cells for its training); a job or cell that fails is
reported with its error and the rest go on.

Ray: ``ray.init(address=None)`` starts a local instance on this machine (no cluster, no dashboard, loopback only)
with ``num_cpus`` CPUs (default: all); ``ray_address`` joins an existing cluster instead. Each task takes one
CPU. ``executor="serial"`` runs everything in this process instead (debugging, and tests that monkeypatch).
"""

from __future__ import annotations

import dataclasses
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

from armbench.core.files import read_json, write_json_atomically
from armbench.experiments.study.cells import run_cell, run_reproduce_job, run_train_job, run_tune_job
from armbench.experiments.study.plan import Cell, Plan

EXECUTORS = ("ray", "serial")


@dataclasses.dataclass
class RunSummary:
    """What one :func:`run_plan` call did: counts of cells and jobs executed and skipped, failures by key, time."""

    cells_run: int = 0
    cells_skipped: int = 0
    jobs_run: int = 0
    jobs_skipped: int = 0
    failures: dict[str, str] = dataclasses.field(default_factory=dict)
    seconds: float = 0.0


def run_cell_with_jobs(cell: Cell, out: str, tune_result: dict[str, Any] | None = None,
                       train_result: dict[str, Any] | None = None) -> dict[str, Any]:
    """A cell whose inputs come from its job's result (a Ray task resolves the references before calling)."""
    gains = tune_result["gains"] if tune_result else None
    run = train_result["run"] if train_result else cell.entry.run
    return run_cell(cell, out, gains=gains, run=run)


def job_data(plan: Plan) -> dict[str, tuple[Callable[..., dict[str, Any]], Any]]:
    """Every job of ``plan`` by key: ``(function, job)``."""
    jobs: dict[str, tuple[Callable[..., dict[str, Any]], Any]] = {}
    for j in plan.train_jobs:
        jobs[j.key] = (run_train_job, j)
    for j in plan.tune_jobs:
        jobs[j.key] = (run_tune_job, j)
    if plan.reproduce_job is not None:
        jobs[plan.reproduce_job.key] = (run_reproduce_job, plan.reproduce_job)
    return jobs


def _job_key_of(cell: Cell) -> tuple[str | None, str | None]:
    """(tune job key, train job key) a cell waits for."""
    from armbench.experiments.study.plan import TrainJob, TuneJob

    e = cell.entry
    if e.kind == "tuned":
        return TuneJob(cell.robot, e.name or "").key, None
    if e.kind in ("residual", "rl") and e.run is None:
        return None, TrainJob(cell.robot, e.base, e.algo or "sac").key
    return None, None


def write_plan(plan: Plan, out: Path) -> None:
    """``out/plan.json``: the profile and the controllers (what the report reads back)."""
    write_json_atomically(out / "plan.json", {
        "profile": plan.profile.to_dict(),
        "entries": [dataclasses.asdict(e) for e in plan.entries],
        "reproduce_link": plan.reproduce_link,
        "eval_seeds": list(plan.profile.eval_seeds),
    })


def run_plan(plan: Plan, out: str | Path, executor: str = "ray", ray_address: str | None = None,
             num_cpus: int | None = None, progress: bool = True) -> RunSummary:
    """Run every job and cell of ``plan`` not yet finished in ``out`` (module docstring)."""
    if executor not in EXECUTORS:
        raise ValueError(f"unknown executor {executor!r}; accepted: {list(EXECUTORS)}")
    if num_cpus is not None and (isinstance(num_cpus, bool) or not isinstance(num_cpus, int) or num_cpus < 1):
        raise ValueError(f"num_cpus must be a positive integer, got {num_cpus!r}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_plan(plan, out)
    t0 = time.perf_counter()
    summary = RunSummary()
    jobs = job_data(plan)
    done_jobs = {k: read_json(out / "jobs" / f"{k}.json") for k in jobs if (out / "jobs" / f"{k}.json").is_file()}
    todo_cells = [c for c in plan.cells if not (out / "cells" / f"{c.key}.json").is_file()]
    summary.cells_skipped = len(plan.cells) - len(todo_cells)
    summary.jobs_skipped = len(done_jobs)
    todo_jobs = [k for k in jobs if k not in done_jobs]
    from tqdm.auto import tqdm

    total = len(plan.cells) + len(jobs)
    with tqdm(total=total, initial=summary.cells_skipped + summary.jobs_skipped, desc="study", unit="cell",
              disable=not progress, dynamic_ncols=True) as bar:
        if executor == "serial":
            _run_serial(plan, out, jobs, done_jobs, todo_jobs, todo_cells, summary, bar)
        else:
            _run_ray(plan, out, jobs, done_jobs, todo_jobs, todo_cells, summary, bar, ray_address, num_cpus)
    summary.seconds = time.perf_counter() - t0
    return summary


def _error_text(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[-1] if text else ''}"


def _run_serial(plan: Plan, out: Path, jobs: dict, done_jobs: dict, todo_jobs: list[str], todo_cells: list[Cell],
                summary: RunSummary, bar: Any) -> None:
    for key in todo_jobs:
        fn, data = jobs[key]
        bar.set_postfix_str(key[-50:])
        try:
            done_jobs[key] = fn(data, str(out))
            summary.jobs_run += 1
        except Exception as exc:  # noqa: BLE001  (reported, the rest goes on)
            summary.failures[key] = _error_text(exc) + "\n" + traceback.format_exc(limit=3)
        bar.update(1)
    for cell in todo_cells:
        tk, rk = _job_key_of(cell)
        bar.set_postfix_str(cell.key[-50:])
        missing = [k for k in (tk, rk) if k is not None and k not in done_jobs]
        if missing:
            summary.failures[cell.key] = f"job {missing[0]} failed"
        else:
            try:
                run_cell_with_jobs(cell, str(out), done_jobs.get(tk) if tk else None,
                                   done_jobs.get(rk) if rk else None)
                summary.cells_run += 1
            except Exception as exc:  # noqa: BLE001
                summary.failures[cell.key] = _error_text(exc)
        bar.update(1)


def init_ray(ray_address: str | None = None, num_cpus: int | None = None) -> bool:
    """Start (or join, with ``ray_address``) Ray; returns whether this call started it (then shut it down)."""
    import ray

    if ray.is_initialized():
        return False
    if ray_address:
        ray.init(address=ray_address, include_dashboard=False, log_to_driver=False)
    else:  # a local instance on the loopback interface: no network, no cluster
        ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False, _node_ip_address="127.0.0.1",
                 object_store_memory=200 * 1024**2)
    return True


def _run_ray(plan: Plan, out: Path, jobs: dict, done_jobs: dict, todo_jobs: list[str], todo_cells: list[Cell],
             summary: RunSummary, bar: Any, ray_address: str | None, num_cpus: int | None) -> None:
    import ray

    if not todo_jobs and not todo_cells:
        return
    started = init_ray(ray_address, num_cpus)
    try:
        refs: dict[Any, str] = {}
        job_refs: dict[str, Any] = {}
        # the longest work first (trainings, then tunings), so that the short cells fill the CPUs around it
        for key in todo_jobs:
            fn, data = jobs[key]
            ref = ray.remote(num_cpus=1, max_retries=0)(fn).remote(data, str(out))
            job_refs[key] = ref
            refs[ref] = key
        remote_cell = ray.remote(num_cpus=1, max_retries=0)(run_cell_with_jobs)
        ordered = sorted(todo_cells, key=lambda c: any(_job_key_of(c)))  # independent cells first
        for cell in ordered:
            tk, rk = _job_key_of(cell)
            tune_arg = job_refs.get(tk, done_jobs.get(tk)) if tk else None
            train_arg = job_refs.get(rk, done_jobs.get(rk)) if rk else None
            ref = remote_cell.remote(cell, str(out), tune_arg, train_arg)
            refs[ref] = cell.key
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                key = refs[ref]
                is_job = key in jobs
                try:
                    result = ray.get(ref)
                    if is_job:
                        done_jobs[key] = result
                        summary.jobs_run += 1
                    else:
                        summary.cells_run += 1
                except Exception as exc:  # noqa: BLE001  (a failed task: reported, the rest goes on)
                    summary.failures[key] = _error_text(exc)
                bar.set_postfix_str(key[-50:])
                bar.update(1)
    finally:
        if started:
            ray.shutdown()


__all__ = ["EXECUTORS", "RunSummary", "init_ray", "job_data", "run_cell_with_jobs", "run_plan",
           "write_plan"]
