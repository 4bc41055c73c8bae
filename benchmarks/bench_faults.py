"""Fault injection: kill ``train`` and ``study`` at random points, resume, and check that nothing was lost or doubled.

Each trial starts a tiny run in a child process (a 400-step SAC training with a checkpoint every 100 steps; a
6-cell study, serial), sends it SIGINT, SIGTERM, two SIGINTs 50 ms apart or SIGKILL at a random point drawn from
a seeded generator (a training step or a number of finished cells, plus a random delay; the start-up and the
final writes included), then runs it again without a kill and checks the result against an uninterrupted run:

- train: the run finished at the configured total (config.yaml and model.zip), the latest complete checkpoint is
  at that total, every file in ``checkpoints/`` belongs to a complete checkpoint (no leftover), the replay buffer
  holds one transition per step but the step of each interruption (none twice), the agent loads;
- study: results.csv has exactly the rows of the uninterrupted study (``wall_s`` aside), every cell file
  validates, no temporary file is left.

It prints one line per trial (signal, time of the kill after the child's start, exit code, resumed OK, steps or
rows equal) and the totals; the exit code is 1 if a trial failed. Expected exit codes: 130 for SIGINT and SIGTERM
(0 if the run finished before it stopped), −9 for SIGKILL. A signal that lands after the run's work is complete
(the child's own exit, the study's report) meets the system's default action (−15, −2): counted apart, not as a
failure, since nothing is lost.

    .venv/bin/python benchmarks/bench_faults.py                       # 30 + 30 trials, ~20 min on 2 busy cores
    .venv/bin/python benchmarks/bench_faults.py --train 10 --study 10 --seed 1 --out runs/faults
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve()
#: the tiny training's budget: a checkpoint every quarter, gradient updates from the first one, no evaluation
TRAIN_STEPS = 400
#: the tiny studies: "default" 2 baselines × 1 scenario × 3 seeds; "small" 1 × 1 × 2
STUDIES = {"default": dict(robots=["puma560"], controllers=["pd", "smc"], scenarios=["nominal"], seeds=3),
           "small": dict(robots=["puma560"], controllers=["pd"], scenarios=["nominal"], seeds=2)}
SIGNALS = ("SIGINT", "SIGTERM", "SIGINT+SIGINT", "SIGKILL")


# ---------------------------------------------------------------------------------------------- the children
def train_config(steps: int = TRAIN_STEPS) -> Any:
    """The tiny training's config (SAC on pd, PUMA, nominal scenario)."""
    from armbench.agents import TrainConfig

    quarter = max(steps // 4, 1)
    return TrainConfig(robot="puma560", base="pd", algo="sac", scenario="nominal", timesteps=steps, seed=3,
                       overrides=dict(learning_starts=quarter, batch_size=32, buffer_size=2000,
                                      checkpoint_freq=quarter, eval_freq=10**9))


def study_profile() -> Any:
    """The quick profile without tuning, agents or reproductions."""
    import dataclasses

    from armbench.experiments.study import load_profile

    return dataclasses.replace(load_profile("quick"), tuned={}, agents=(), reproduce="none")


def run_study_here(out: str | Path, size: str = "default") -> Any:
    """The tiny study ``size`` (:data:`STUDIES`) into ``out``, in this process."""
    from armbench.experiments.study import run_study

    return run_study(study_profile(), out, executor="serial", progress=False, plots=False, **STUDIES[size])


def child(kind: str, out: str, size: str) -> int:
    """A child process: the run, printing ``start`` and (train) ``step N`` lines; 130 when interrupted. Signals are
    guarded as the ``armbench`` command guards them (:class:`armbench.core.files.ProcessSignals`)."""
    from armbench.core.files import ProcessSignals

    with ProcessSignals(f"child {kind}"):
        try:
            return _child(kind, out, size)
        except KeyboardInterrupt:  # a signal after the run's own guard ended (its last writes done): as the CLI does
            print("interrupted (after the run)", flush=True)
            return 130


def _child(kind: str, out: str, size: str) -> int:
    if kind == "train":
        from armbench.agents.training import TrainingInterrupted, train
        from stable_baselines3.common.callbacks import BaseCallback

        class Steps(BaseCallback):
            def _on_step(self) -> bool:
                print(f"step {self.num_timesteps}", flush=True)
                return True

        cfg = train_config(int(size))
        print("start", flush=True)
        try:
            train(cfg, out, resume=True, progress=False, callbacks=[Steps()])
        except TrainingInterrupted as exc:
            print(f"interrupted {exc}", flush=True)
            return 130
        except KeyboardInterrupt:
            print("interrupted (before training)", flush=True)
            return 130
    else:
        import armbench.experiments.study  # noqa: F401  (the imports before "start")

        print("start", flush=True)
        try:
            run_study_here(out, size)
        except KeyboardInterrupt as exc:
            print(f"interrupted {exc}", flush=True)
            return 130
    print("finished", flush=True)
    return 0


# --------------------------------------------------------------------------------------------- the parent
class Child:
    """A child process whose stdout lines are collected by a thread (``lines``: (time after start, text))."""

    def __init__(self, kind: str, out: Path, log: Path, size: str):
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        self.err = open(log, "a")  # noqa: SIM115  (closed in wait)
        self.proc = subprocess.Popen([sys.executable, str(HERE), "--child", kind, str(out), size],
                                     stdout=subprocess.PIPE, stderr=self.err, text=True, env=env)
        self.t0 = time.monotonic()
        self.lines: queue.Queue[tuple[float, str]] = queue.Queue()
        self.seen: list[str] = []
        self.started_at: float | None = None
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.put((time.monotonic(), line.strip()))

    def poll_lines(self, timeout: float = 0.01) -> None:
        try:
            while True:
                t, line = self.lines.get(timeout=timeout)
                self.seen.append(line)
                if line == "start" and self.started_at is None:
                    self.started_at = t
                timeout = 0.0
        except queue.Empty:
            pass

    def step(self) -> int:
        return max([int(x.split()[1]) for x in self.seen if x.startswith("step ")], default=0)

    def wait(self, timeout: float = 300.0) -> int:
        try:
            rc = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            rc = self.proc.wait()
        self.poll_lines(0.2)
        self.err.close()
        return rc


def _send(proc: subprocess.Popen, what: str) -> None:
    names = what.split("+")
    for i, name in enumerate(names):
        if i:
            time.sleep(0.05)
        try:
            os.kill(proc.pid, getattr(signal, name))
        except ProcessLookupError:
            return


def kill_at_random(kind: str, out: Path, rng: np.random.Generator, what: str, log: Path, size: str,
                   between: tuple[int, int], delay: float | None = None) -> dict[str, Any]:
    """One child run of ``kind`` (``size``: the training's steps or the study's name) killed by ``what`` once it
    reached a random step (train) or number of finished cells (study) in ``between`` (both ends included: 0 is
    the start-up, once the run began; the total is the final writes), after a random delay (at most ``delay`` s);
    returns what happened."""
    c = Child(kind, out, log, size)
    target = int(rng.integers(between[0], between[1] + 1))
    if delay is None:
        delay = 2.0 if target == 0 else (0.3 if kind == "train" else 1.5)
    delay = float(rng.uniform(0.0, delay))
    deadline = time.monotonic() + 300
    sent_at = None
    while c.proc.poll() is None and time.monotonic() < deadline:
        c.poll_lines()
        if c.started_at is None:
            continue
        if kind == "train":
            reached = c.step() >= target
        else:
            reached = (out / "plan.json").is_file() and len(list((out / "cells").glob("*.json"))) >= target
        if reached:
            time.sleep(delay)
            sent_at = time.monotonic() - c.started_at
            _send(c.proc, what)
            break
    rc = c.wait()
    return {"target": target, "time": sent_at, "rc": rc, "lines": c.seen}


def finish(kind: str, out: Path, log: Path, size: str) -> dict[str, Any]:
    """The child run again, without a kill."""
    c = Child(kind, out, log, size)
    rc = c.wait()
    return {"rc": rc, "lines": c.seen}


def expected_rc(what: str, rc: int, lines: list[str]) -> bool:
    """The exit code a kill should give: 130 for SIGINT/SIGTERM (0 if the run had finished first), −9 for SIGKILL."""
    if what == "SIGKILL":
        return rc in (-9, 0)
    return rc == 130 or (rc == 0 and "finished" in lines)


def after_the_work(what: str, rc: int, done: bool) -> bool:
    """Whether the signal ended the child by the system's default action once its work was complete (after the
    guarded part: the child's own exit, the study's report), which armbench's handlers do not cover."""
    return done and rc == -getattr(signal, what.split("+")[-1])


def train_done(run: Path, total: int = TRAIN_STEPS) -> bool:
    """Whether the run folder holds a finished run."""
    import yaml

    try:
        status = yaml.safe_load((run / "config.yaml").read_text())["status"]
    except (OSError, KeyError, TypeError, yaml.YAMLError):
        return False
    return status == {"finished": True, "num_timesteps": total} and (run / "model.zip").is_file()


def study_done(out: Path, n_cells: int) -> bool:
    """Whether every cell of the study has a valid file."""
    from armbench.experiments.study.report import read_cell

    try:
        return sum(1 for p in (out / "cells").glob("*.json") if read_cell(p, p.stem)) == n_cells
    except ValueError:
        return False


def check_train(run: Path, resumes: int, total: int = TRAIN_STEPS) -> tuple[bool, str]:
    """Whether the run folder is a finished run at the total with nothing lost or doubled (and why not)."""
    import pickle

    import yaml
    from armbench.agents import load_agent
    from armbench.agents.training import _scan, checkpoints
    from stable_baselines3.common.save_util import load_from_zip_file

    status = yaml.safe_load((run / "config.yaml").read_text())["status"]
    if status != {"finished": True, "num_timesteps": total}:
        return False, f"status {status}"
    steps = int(load_from_zip_file(run / "model.zip", load_data=True)[0]["num_timesteps"])
    if steps != total:
        return False, f"model.zip at {steps} steps"
    ckpts = checkpoints(run)
    if not ckpts or ckpts[-1].steps != total or not ckpts[-1].resumable:
        return False, f"latest checkpoint {ckpts[-1].steps if ckpts else None}"
    left = _scan(run).leftovers + sorted(run.glob(".*.tmp"))
    if left:
        return False, f"leftovers {[p.name for p in left]}"
    with open(ckpts[-1].files["replay"], "rb") as fh:
        size = pickle.load(fh).size()
    if not total - 1 - resumes <= size <= total:
        return False, f"replay buffer of {size} transitions after {resumes} resume(s)"
    load_agent(run)
    return True, f"{total} steps, buffer {size}"


def result_rows(out: Path) -> list[dict[str, str]]:
    """results.csv without the wall time (the one column that differs between runs)."""
    import csv

    with (out / "results.csv").open(newline="") as fh:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(fh)]


def check_study(out: Path, reference: list[dict[str, str]]) -> tuple[bool, str]:
    """Whether the study holds exactly the reference rows, every cell file valid, no temporary file."""
    from armbench.experiments.study.report import read_cell

    rows = result_rows(out)
    if rows != reference:
        keys = [(r["controller"], r["seed"]) for r in rows]
        return False, f"{len(rows)} rows ({len(set(keys))} distinct) instead of {len(reference)}, or other values"
    cells = sorted((out / "cells").glob("*.json"))
    for p in cells:
        read_cell(p, p.stem)
    tmp = [p.name for sub in ("cells", "jobs", "traces") for p in (out / sub).glob(".*.tmp")]
    if len(cells) != len(reference) or tmp:
        return False, f"{len(cells)} cell files, temporaries {tmp}"
    return True, f"{len(rows)} rows"


def mid_run_resumes(lines: list[str], total: int) -> int:
    """How many of a child's output ``lines`` say it resumed from a checkpoint before the total."""
    return sum(1 for x in lines if "resuming from" in x and f"({total} of" not in x)


def train_trial(root: Path, rng: np.random.Generator, what: str, log: Path) -> dict[str, Any]:
    """Kill a tiny training once, resume it, check it."""
    run = root / "run"
    shutil.rmtree(run, ignore_errors=True)
    kill = kill_at_random("train", run, rng, what, log, str(TRAIN_STEPS), (0, TRAIN_STEPS))
    done = train_done(run)
    again = finish("train", run, log, str(TRAIN_STEPS))
    resumes = mid_run_resumes(again["lines"], TRAIN_STEPS)
    ok, why = check_train(run, resumes) if again["rc"] == 0 else (False, f"resume exited {again['rc']}")
    return {"kind": "train", "signal": what, "time": kill["time"], "at": f"step {kill['target']}", "rc": kill["rc"],
            "rc_ok": expected_rc(what, kill["rc"], kill["lines"]), "after_work": after_the_work(what, kill["rc"], done),
            "resumed": again["rc"] == 0, "equal": ok, "why": why, "resumed_mid_run": resumes}


def study_trial(root: Path, rng: np.random.Generator, what: str, log: Path, reference: list[dict[str, str]]
                ) -> dict[str, Any]:
    """Kill a tiny study once, rerun it, check its rows."""
    out = root / "study"
    shutil.rmtree(out, ignore_errors=True)
    kill = kill_at_random("study", out, rng, what, log, "default", (0, len(reference)))
    done = study_done(out, len(reference))
    again = finish("study", out, log, "default")
    ok, why = check_study(out, reference) if again["rc"] == 0 else (False, f"rerun exited {again['rc']}")
    return {"kind": "study", "signal": what, "time": kill["time"], "at": f"{kill['target']} cells", "rc": kill["rc"],
            "rc_ok": expected_rc(what, kill["rc"], kill["lines"]), "after_work": after_the_work(what, kill["rc"], done),
            "resumed": again["rc"] == 0, "equal": ok, "why": why}


def _line(i: int, r: dict[str, Any]) -> str:
    t = "—" if r["time"] is None else f"{r['time']:6.2f} s"
    note = "" if r["rc_ok"] else " (after the work: the default action)" if r["after_work"] else " (unexpected)"
    return (f"{r['kind']:5s} {i:2d}  {r['signal']:13s} at {r['at']:10s} t={t}  exit {r['rc']:4d}{note}"
            f"  resumed {'OK' if r['resumed'] else 'FAILED'}  "
            f"{'rows' if r['kind'] == 'study' else 'steps'} equal {'yes' if r['equal'] else 'NO'}  ({r['why']})")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--train", type=int, default=30, help="kills during train (default 30)")
    p.add_argument("--study", type=int, default=30, help="kills during study (default 30)")
    p.add_argument("--seed", type=int, default=0, help="seed of the kill points and signals (default 0)")
    p.add_argument("--out", help="work folder (default: a temporary one, deleted)")
    p.add_argument("--json", help="also write every trial as JSON to this file")
    p.add_argument("--child", nargs=3, metavar=("KIND", "OUT", "SIZE"), help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child:
        return child(*args.child)
    rng = np.random.default_rng(args.seed)
    root = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="bench-faults-"))
    root.mkdir(parents=True, exist_ok=True)
    log = root / "children.log"
    results: list[dict[str, Any]] = []
    t0 = time.monotonic()
    try:
        for i in range(args.train):
            r = train_trial(root, rng, SIGNALS[int(rng.integers(len(SIGNALS)))], log)
            results.append(r)
            print(_line(i, r), flush=True)
        if args.study:
            ref_dir = root / "study-reference"
            shutil.rmtree(ref_dir, ignore_errors=True)
            run_study_here(ref_dir)
            reference = result_rows(ref_dir)
            for i in range(args.study):
                r = study_trial(root, rng, SIGNALS[int(rng.integers(len(SIGNALS)))], log, reference)
                results.append(r)
                print(_line(i, r), flush=True)
    finally:
        if not args.out:
            shutil.rmtree(root, ignore_errors=True)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))
    print()
    bad = 0
    for kind in ("train", "study"):
        rs = [r for r in results if r["kind"] == kind]
        if not rs:
            continue
        by = {s: sum(r["signal"] == s for r in rs) for s in SIGNALS}
        ok = sum(r["resumed"] and r["equal"] and (r["rc_ok"] or r["after_work"]) for r in rs)
        bad += len(rs) - ok
        late = sum(r["after_work"] and not r["rc_ok"] for r in rs)
        print(f"{kind}: {len(rs)} kills ({', '.join(f'{k} {v}' for k, v in by.items())}): resumed OK "
              f"{sum(r['resumed'] for r in rs)}/{len(rs)}, {'steps' if kind == 'train' else 'rows'} equal "
              f"{sum(r['equal'] for r in rs)}/{len(rs)}, expected exit code {sum(r['rc_ok'] for r in rs)}/{len(rs)}"
              + (f" ({late} after the work was done, ended by the signal's default action)" if late else ""))
    print(f"total: {len(results) - bad}/{len(results)} trials passed, {(time.monotonic() - t0) / 60:.1f} min")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
