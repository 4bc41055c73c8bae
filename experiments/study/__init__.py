"""The classical-versus-learned study: ``armbench study --profile quick|full``.

Across both robots and the named disturbance scenarios (:mod:`armbench.core.scenarios`), every cell — robot ×
controller × scenario × evaluation seed — is one 3 s episode on the PyBullet plant: the seeds' controllers with
their default gains, tuned versions, residual agents on top of them and pure RL. Modules:

- :mod:`~.plan`: profiles (``profiles.yaml``), controllers, jobs and cells, seed ranges;
- :mod:`~.cells`: one cell / one job (tuning, training, reproductions), each writing its result atomically;
- :mod:`~.runner`: Ray tasks (local by default), resume, progress bar;
- :mod:`~.statistics`: means with 95% t intervals, paired tests, Holm's correction;
- :mod:`~.report`, :mod:`~.plots`: results.csv, report.md, best.json, PNG plots.

    from armbench.experiments.study import run_study
    result = run_study("quick", "runs/study-quick")
    print(result.summary_text())
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from armbench.experiments.study.plan import Plan, Profile, build_plan, load_profile, profile_names
from armbench.experiments.study.runner import RunSummary, run_plan


@dataclasses.dataclass
class StudyResult:
    """A finished (or resumed) study: its plan, what the run did, the rows and the written files."""

    plan: Plan
    out: Path
    run: RunSummary
    rows: list[dict[str, Any]]
    paths: dict[str, Path]

    def summary_text(self) -> str:
        """What the command prints: the compact RMS table per robot, the best controllers, the report's path."""
        from armbench.experiments.study.report import best_per_robot, order_of, summary_table

        lines = [f"study {self.plan.profile.name}: {self.run.cells_run} cell(s) and {self.run.jobs_run} job(s) run, "
                 f"{self.run.cells_skipped} cell(s) and {self.run.jobs_skipped} job(s) already done, "
                 f"{len(self.run.failures)} failed, {self.run.seconds / 60:.1f} min", ""]
        if self.rows:
            lines.append("mean RMS tracking error (mrad) over the seeds; * best of the scenario, ! a seed diverged")
            for robot in order_of(self.rows, "robot"):
                lines += [summary_table(self.rows, robot, markdown=False), ""]
            for robot, b in best_per_robot(self.rows).items():
                lines.append(f"best on {robot}: {b['controller']} ({b['kind']}), mean RMS {b['score'] * 1e3:.3g} mrad")
        lines.append(f"report: {self.paths.get('report', self.out / 'report.md')}")
        return "\n".join(lines)


def run_study(
    profile: str | Profile,
    out: str | Path,
    robots: Sequence[str] | None = None,
    controllers: Sequence[str] | None = None,
    scenarios: Sequence[str] | None = None,
    seeds: int | None = None,
    agents: Sequence[str | Path] | None = None,
    reproduce: str | None = None,
    executor: str = "ray",
    ray_address: str | None = None,
    num_cpus: int | None = None,
    plots: bool = True,
    progress: bool = True,
    command: str | None = None,
) -> StudyResult:
    """Plan, run (skipping what ``out`` already holds) and report a study; see :func:`~.plan.build_plan` for the
    narrowing options and :func:`~.runner.run_plan` for ``executor``, ``ray_address`` and ``num_cpus``."""
    from armbench.experiments.study.report import load_rows, write_outputs

    plan = build_plan(profile, robots=robots, controllers=controllers, scenarios=scenarios, seeds=seeds,
                      agents=agents, reproduce=reproduce)
    out = Path(out)
    summary = run_plan(plan, out, executor=executor, ray_address=ray_address, num_cpus=num_cpus, progress=progress)
    _log_invocation(out, summary, command)
    rows = load_rows(out, [c.key for c in plan.cells])
    paths = write_outputs(rows, out, command=command, plots=plots) if rows else {}
    return StudyResult(plan, out, summary, rows, paths)


def _log_invocation(out: Path, summary: RunSummary, command: str | None) -> None:
    """Append this invocation (UTC end time, wall time, cells and jobs run) to ``out/invocations.json``."""
    import datetime

    from armbench.core.files import move_aside, read_json, write_json_atomically

    path = out / "invocations.json"
    log: list[Any] = []
    if path.is_file():
        try:
            log = read_json(path)
        except (OSError, ValueError):
            log = None
        if not isinstance(log, list):  # a damaged log is kept aside; the results do not depend on it
            print(f"warning: {path} is not a list of invocations; moved to {move_aside(path)}, starting a new one",
                  file=sys.stderr)
            log = []
    log.append({"finished_utc": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
                "seconds": round(summary.seconds, 1), "cells_run": summary.cells_run, "jobs_run": summary.jobs_run,
                "cells_skipped": summary.cells_skipped, "failures": len(summary.failures), "command": command})
    write_json_atomically(path, log)


__all__ = ["Plan", "Profile", "RunSummary", "StudyResult", "build_plan", "load_profile", "profile_names",
           "run_plan", "run_study"]
