"""Running a study's plan: every job and cell as a Ray task, results written atomically, finished work skipped.

Layout of the run folder ``out``:

- ``plan.json``: the profile (after the command's overrides) and the controllers;
- ``jobs/<key>.json``: a finished tuning, training or reproduction job (tuned gains, agent run folder, ...);
- ``agents/<key>/``: the agents the study trained (``armbench.agents.train``, resumable);
- ``cells/<key>.json``: a finished cell (its results row); ``traces/<key>.npz``: the time series of trace cells;
- ``results.csv``, ``report.md``, ``best.json``, ``*.png``: assembled by :mod:`~armbench.experiments.study.report`.

A rerun with the same ``out`` reads back every existing job and cell file and submits only the missing ones and
those that do not validate (:func:`~.report.read_cell`: unreadable, truncated, empty, missing keys, a non-finite
number, another cell's row): a bad file is moved aside to ``<name>.bad`` with a one-line warning and recomputed,
so rows are neither lost nor duplicated. Cells depend on their jobs through Ray object references (a tuned
controller's cells wait for its tuning, an agent's cells for its training); a job or cell that fails is reported
with its error and the rest go on.

Signals: SIGINT (Ctrl-C) and SIGTERM are handled alike. The first lets the running units finish — a cell's
episode (its file is written), an agent's training up to its next step and a checkpoint (``armbench.agents.train``)
— submits nothing more and raises :class:`StudyInterrupted` (a ``KeyboardInterrupt``: ``armbench study`` exits 130
for either signal); tunings and reproductions, which have no unit to stop at, stop at once and rerun. A second
signal stops at once (a cell being computed is lost, never half-written). SIGKILL loses the running units only.

Ray: ``ray.init(address=None)`` starts a local instance on this machine (no cluster, no dashboard, loopback only)
with ``num_cpus`` CPUs (default: all); ``ray_address`` joins an existing cluster instead. Each task takes one
CPU. ``executor="serial"`` runs everything in this process instead (debugging, and tests that monkeypatch).
"""

from __future__ import annotations

import dataclasses
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

from armbench.core.files import StopSignals, move_aside, read_json, write_json_atomically
from armbench.experiments.study.cells import run_cell, run_reproduce_job, run_train_job, run_tune_job
from armbench.experiments.study.plan import Cell, Plan

EXECUTORS = ("ray", "serial")
#: how long the Ray executor waits, after a signal, for the running cells and trainings to finish their unit, s
GRACE_SECONDS = 120.0


class StudyInterrupted(KeyboardInterrupt):
    """The study stopped by SIGINT, SIGTERM or ``KeyboardInterrupt``; what finished is kept, a rerun continues."""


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
        return TuneJob(cell.robot, e.name or "", model=e.model).key, None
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


def _warn(text: str) -> None:
    print(f"warning: {text}", file=sys.stderr, flush=True)


def _job_problem(key: str, data: Any) -> str | None:
    """Why a job result does not validate (``None``: it does)."""
    if not isinstance(data, dict):
        return "not a JSON object"
    if data.get("key") != key:
        return f"key {data.get('key')!r}"
    need = {"train": ("run", str), "tune": ("gains", dict), "reproduce": ("reports", dict)}.get(key.split("__")[0])
    if need is not None and not isinstance(data.get(need[0]), need[1]):
        return f"no valid {need[0]!r}"
    if key.startswith("train__") and not Path(data["run"], "model.zip").is_file():
        return f"its agent {data['run']} has no model.zip"
    return None


def _finished_job(out: Path, key: str) -> dict[str, Any] | None:
    """The result of job ``key`` if its file exists and validates; a bad file is moved aside (warned)."""
    path = out / "jobs" / f"{key}.json"
    if not path.is_file():
        return None
    try:
        data = read_json(path)
        problem = _job_problem(key, data)
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        problem = f"not readable JSON ({type(exc).__name__})"
    if problem is None:
        return data
    _warn(f"{path}: not a valid job result ({problem}); moved to {move_aside(path).name}, the job runs again")
    return None


def _finished_cell(out: Path, cell: Cell) -> bool:
    """Whether ``cell``'s file exists and validates against the cell (and its trace exists, for a trace cell); a
    bad file is moved aside (warned)."""
    from armbench.experiments.study.report import read_cell

    path = out / "cells" / f"{cell.key}.json"
    if not path.is_file():
        return False
    try:
        row = read_cell(path, cell.key)
        if (row["kind"], row["seed_index"]) != (cell.entry.kind, cell.index):
            raise ValueError(f"kind {row['kind']!r}, seed_index {row['seed_index']} instead of {cell.entry.kind!r}, "
                             f"{cell.index}")
        if cell.trace and not _is_npz(out / "traces" / f"{cell.key}.npz"):
            raise ValueError(f"its trace traces/{cell.key}.npz is missing or damaged")
    except ValueError as exc:
        _warn(f"{path}: not a valid cell file ({exc}); moved to {move_aside(path).name}, the cell runs again")
        return False
    return True


def _is_npz(path: Path) -> bool:
    import zipfile

    try:
        with zipfile.ZipFile(path) as z:
            return z.testzip() is None
    except (OSError, zipfile.BadZipFile):
        return False


def _remove_temporaries(out: Path) -> None:
    """Delete the temporary files an interrupted atomic write left in the study's result folders (one warning)."""
    found = [p for sub in ("cells", "jobs", "traces") if (out / sub).is_dir() for p in (out / sub).glob(".*.tmp")]
    for p in found:
        p.unlink(missing_ok=True)
    if found:
        _warn(f"{out}: removed {len(found)} temporary file(s) left by an interrupted write")


def run_plan(plan: Plan, out: str | Path, executor: str = "ray", ray_address: str | None = None,
             num_cpus: int | None = None, progress: bool = True) -> RunSummary:
    """Run every job and cell of ``plan`` not yet finished in ``out`` (module docstring).

    :raises StudyInterrupted: on SIGINT/SIGTERM or ``KeyboardInterrupt``, once the running units are done.
    """
    if executor not in EXECUTORS:
        raise ValueError(f"unknown executor {executor!r}; accepted: {list(EXECUTORS)}")
    if num_cpus is not None and (isinstance(num_cpus, bool) or not isinstance(num_cpus, int) or num_cpus < 1):
        raise ValueError(f"num_cpus must be a positive integer, got {num_cpus!r}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with StopSignals(f"armbench study {out}", unit="cell") as stop:
        write_plan(plan, out)
        t0 = time.perf_counter()
        summary = RunSummary()
        jobs = job_data(plan)
        _remove_temporaries(out)
        done_jobs = {k: r for k in jobs if (r := _finished_job(out, k)) is not None}
        todo_cells = [c for c in plan.cells if not _finished_cell(out, c)]
        summary.cells_skipped = len(plan.cells) - len(todo_cells)
        summary.jobs_skipped = len(done_jobs)
        todo_jobs = [k for k in jobs if k not in done_jobs]
        from tqdm.auto import tqdm

        total = len(plan.cells) + len(jobs)
        try:
            with tqdm(total=total, initial=summary.cells_skipped + summary.jobs_skipped, desc="study", unit="cell",
                      disable=not progress, dynamic_ncols=True) as bar:
                if executor == "serial":
                    _run_serial(plan, out, jobs, done_jobs, todo_jobs, todo_cells, summary, bar, stop)
                else:
                    _run_ray(plan, out, jobs, done_jobs, todo_jobs, todo_cells, summary, bar, ray_address, num_cpus,
                             stop)
        except KeyboardInterrupt:
            stop.request()
        summary.seconds = time.perf_counter() - t0
        left = len(todo_cells) + len(todo_jobs) - summary.cells_run - summary.jobs_run - len(summary.failures)
        if stop.requested and left > 0:
            how = f" by {stop.signal_name}" if stop.signal_name else ""
            raise StudyInterrupted(f"study interrupted{how}: {summary.cells_run} cell(s) and {summary.jobs_run} "
                                   f"job(s) finished in this run, {left} to go; rerun with the same --out {out} to "
                                   "continue") from None
    return summary


def _error_text(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[-1] if text else ''}"


def _run_serial(plan: Plan, out: Path, jobs: dict, done_jobs: dict, todo_jobs: list[str], todo_cells: list[Cell],
                summary: RunSummary, bar: Any, stop: StopSignals | None = None) -> None:
    stop = stop or StopSignals("study")
    for key in todo_jobs:
        if stop.requested:
            return
        fn, data = jobs[key]
        bar.set_postfix_str(key[-50:])
        try:
            if fn is run_train_job:  # the training handles the signals itself: it stops at a step and checkpoints
                done_jobs[key] = fn(data, str(out))
            else:
                with stop.immediate():
                    done_jobs[key] = fn(data, str(out))
            summary.jobs_run += 1
        except Exception as exc:  # noqa: BLE001  (reported, the rest goes on)
            summary.failures[key] = _error_text(exc) + "\n" + traceback.format_exc(limit=3)
        bar.update(1)
    for cell in todo_cells:
        if stop.requested:  # the cell before this one finished and wrote its file
            return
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


def run_cell_task(cell: Cell, out: str, tune_result: dict[str, Any] | None = None,
                  train_result: dict[str, Any] | None = None) -> dict[str, Any]:
    """:func:`run_cell_with_jobs` as a Ray task: a signal (Ray's cancel interrupts the worker's main thread, a
    Ctrl-C reaches it too) lets the episode finish and its file be written before the task ends."""
    with StopSignals(f"cell {cell.key}", unit="cell"):
        return run_cell_with_jobs(cell, out, tune_result, train_result)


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
             summary: RunSummary, bar: Any, ray_address: str | None, num_cpus: int | None,
             stop: StopSignals | None = None) -> None:
    import ray
    from ray.exceptions import TaskCancelledError

    stop = stop or StopSignals("study")
    if not todo_jobs and not todo_cells:
        return
    started = init_ray(ray_address, num_cpus)
    stop.install()  # over Ray's own SIGTERM handler, which would end the driver at once
    try:
        if stop.requested:
            return
        refs: dict[Any, str] = {}
        job_refs: dict[str, Any] = {}
        # the longest work first (trainings, then tunings), so that the short cells fill the CPUs around it
        for key in todo_jobs:
            fn, data = jobs[key]
            ref = ray.remote(num_cpus=1, max_retries=0)(fn).remote(data, str(out))
            job_refs[key] = ref
            refs[ref] = key
        remote_cell = ray.remote(num_cpus=1, max_retries=0)(run_cell_task)
        ordered = sorted(todo_cells, key=lambda c: any(_job_key_of(c)))  # independent cells first
        cells = {c.key: c for c in todo_cells}
        for cell in ordered:
            tk, rk = _job_key_of(cell)
            tune_arg = job_refs.get(tk, done_jobs.get(tk)) if tk else None
            train_arg = job_refs.get(rk, done_jobs.get(rk)) if rk else None
            ref = remote_cell.remote(cell, str(out), tune_arg, train_arg)
            refs[ref] = cell.key
        pending = list(refs)
        cancelled_at = None
        while pending:
            ready, pending = ray.wait(pending, num_returns=1, timeout=0.25)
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
                except TaskCancelledError:  # stopped by a signal: not a failure (a cell may have finished first)
                    if not is_job and (out / "cells" / f"{key}.json").is_file() and _finished_cell(out, cells[key]):
                        summary.cells_run += 1
                except Exception as exc:  # noqa: BLE001  (a failed task: reported, the rest goes on)
                    summary.failures[key] = _error_text(exc)
                bar.set_postfix_str(key[-50:])
                bar.update(1)
            if stop.requested and cancelled_at is None:  # queued tasks never start, running ones end their unit
                for ref in pending:
                    ray.cancel(ref, force=False)
                cancelled_at = time.monotonic()
            elif cancelled_at is not None and time.monotonic() - cancelled_at > GRACE_SECONDS:
                return
    finally:
        if started:
            ray.shutdown()


__all__ = ["EXECUTORS", "GRACE_SECONDS", "RunSummary", "StudyInterrupted", "init_ray", "job_data", "run_cell_task",
           "run_cell_with_jobs", "run_plan", "write_plan"]
