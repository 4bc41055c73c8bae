"""The residual benchmark: residual agents against their bases alone, and pure RL, per robot and scenario.

For each robot (PyBullet plant): train (resumable, one run at a time) a residual agent on each base of ``--bases``
(default ctc-pd and smc) and a pure RL agent (``--no-pure`` skips it), all with ``--algo`` (default SAC), the quick
profile and the default training mixture (:data:`armbench.agents.config.DEFAULT_TRAIN_SCENARIO`, which holds
time-varying, noise40, sensor-noise and realistic out). Then run each agent (its selected ``best_model.zip``, and
with ``--models best final`` also ``model.zip``) and its base alone on ``--episodes`` evaluation seeds from 95 000
(held out from training, whose seeds are in [0, 80 000), and from the selection on 90 000–90 009), on every
scenario of ``--scenarios``.

Per robot × scenario × agent it reports, over the seeds (mean ± 95% CI, Student t): the RMS tracking error (all
joints, mrad), the paired ratio RMS_agent / RMS_base (per seed, then mean ± CI; < 1: the agent is better), the
paired ratio of the chattering index Σ|Δτ|/T (sum over joints) and the diverged episodes; pure RL has no base, so
its rows give the RMS and the divergence count. Targets (:func:`verdicts` prints each, met or missed, on the
seed-mean of the paired ratios): a residual agent never more than 3 % worse than its base in any scenario,
nominal included; over ctc-pd at least 50 % lower RMS in constant, payload and realistic; over any other base lower
RMS in at least two disturbed scenarios; a chattering ratio of at most 1.5 everywhere; pure RL never diverging.

Writes ``<out>/results.json`` (every per-seed value) and ``<out>/report.md`` (the table), and prints the table.

    .venv/bin/python benchmarks/bench_residual.py --robots puma560 --scenarios nominal realistic --timesteps 40000
    .venv/bin/python benchmarks/bench_residual.py --robots puma560 --scenarios nominal noise40 --timesteps 2000 \\
        --bases ctc-pd --set learning_starts=300 critic_burn_in=100 eval_freq=1000 --out runs/bench_tiny
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from armbench.core.seeds import EVALUATE_SEED_START


def _value(text: str) -> Any:
    import yaml

    return yaml.safe_load(text)


def train_agent(robot: str, base: str, algo: str, out: Path, timesteps: int | None, seed: int,
                overrides: dict[str, Any], config: dict[str, Any] | None = None) -> tuple[Path, float]:
    """Train (or resume, or skip a finished) run ``<out>/<robot>/<algo>+<base>``; (run folder, wall seconds).
    ``config``: further TrainConfig fields (e.g. ``gate``); pure RL (``base="none"``) takes only those that apply
    to it (not the gate's)."""
    from armbench.agents import TrainConfig, train

    config = dict(config or {})
    if base == "none":
        config = {k: v for k, v in config.items() if not k.startswith("gate")}
    cfg = TrainConfig(robot=robot, base=base, algo=algo, timesteps=timesteps, seed=seed, profile="quick",
                      backend="pybullet", overrides=overrides or None, **config)
    run = out / robot / f"{algo}+{base}"
    t0 = time.time()
    train(cfg, run, resume=True, progress=False)
    return run, time.time() - t0


def evaluate_run(run: Path, which: str, scenarios: list[str], episodes: int, seed_start: int) -> dict[str, Any]:
    """Per scenario, the per-seed RMS (rad), chattering (N·m/s) and divergence of the agent and its base."""
    from armbench.agents import load_agent
    from armbench.agents.evaluation import evaluate

    agent = load_agent(run / ("best_model.zip" if which == "best" else "model.zip"))
    out: dict[str, Any] = {}
    for scenario in scenarios:
        ev = evaluate(agent, scenario=scenario, episodes=episodes, seed_start=seed_start)
        out[scenario] = {who: {"rms": ev.values(who, 0).tolist(), "chattering": ev.values(who, 4).tolist(),
                               "diverged": int(sum(r.diverged for r in ev.records[who]))} for who in ev.records}
    return out


def _ci(x: list[float], scale: float = 1.0) -> str:
    from armbench.agents.evaluation import mean_ci95

    m, h = mean_ci95([scale * v for v in x])
    return f"{m:.4g} ± {h:.2g}"


def table(results: list[dict[str, Any]]) -> str:
    """The markdown table of the entries of :func:`main`."""
    import numpy as np

    lines = ["| robot | scenario | controller | RMS, mrad | RMS / base (paired) | chattering / base (paired) | "
             "diverged |", "|---|---|---|---|---|---|---|"]
    seen_base: set[tuple[str, str, str]] = set()
    for entry in results:
        for scenario, cell in entry["scenarios"].items():
            agent = cell["agent"]
            if "base" in cell and (entry["robot"], scenario, entry["base"]) not in seen_base:
                seen_base.add((entry["robot"], scenario, entry["base"]))
                b = cell["base"]
                lines.append(f"| {entry['robot']} | {scenario} | {entry['base']} alone | {_ci(b['rms'], 1e3)} | — | "
                             f"— | {b['diverged']} |")
            label = f"{entry['label']} ({entry['which']})"
            if "base" in cell:
                b = cell["base"]
                ratio = list(np.asarray(agent["rms"]) / np.asarray(b["rms"]))
                chat = list(np.asarray(agent["chattering"]) / np.maximum(np.asarray(b["chattering"]), 1e-12))
                lines.append(f"| {entry['robot']} | {scenario} | {label} | {_ci(agent['rms'], 1e3)} | {_ci(ratio)} | "
                             f"{_ci(chat)} | {agent['diverged']} |")
            else:
                lines.append(f"| {entry['robot']} | {scenario} | {label} | {_ci(agent['rms'], 1e3)} | — | — | "
                             f"{agent['diverged']} |")
    return "\n".join(lines)


#: the scenarios where a residual over ctc-pd must halve the RMS
HALVED = ("constant", "payload", "realistic")


def verdicts(results: list[dict[str, Any]]) -> str:
    """One line per agent and target (module docstring): the figure, the target and met / missed."""
    import numpy as np

    lines = []
    for entry in results:
        who = f"{entry['robot']} {entry['label']} ({entry['which']})"
        cells = entry["scenarios"]
        if entry["base"] == "none":
            diverged = sum(c["agent"]["diverged"] for c in cells.values())
            lines.append(f"- {who}: {diverged} diverged episodes (target 0): {'met' if diverged == 0 else 'missed'}")
            continue
        ratio = {s: float(np.mean(np.asarray(c["agent"]["rms"]) / np.asarray(c["base"]["rms"])))
                 for s, c in cells.items()}
        chat = {s: float(np.mean(np.asarray(c["agent"]["chattering"])
                                 / np.maximum(np.asarray(c["base"]["chattering"]), 1e-12))) for s, c in cells.items()}
        worst = max(ratio, key=ratio.get)
        lines.append(f"- {who}: worst RMS ratio {ratio[worst]:.3f} ({worst}; target <= 1.03): "
                     f"{'met' if ratio[worst] <= 1.03 else 'missed'}")
        if entry["base"] == "ctc-pd":
            for s in (s for s in HALVED if s in ratio):
                lines.append(f"- {who}: RMS ratio {ratio[s]:.3f} in {s} (target <= 0.5): "
                             f"{'met' if ratio[s] <= 0.5 else 'missed'}")
        else:
            better = [s for s, r in ratio.items() if s != "nominal" and r < 1.0]
            lines.append(f"- {who}: lower RMS than its base in {len(better)} disturbed scenario(s) {better} (target "
                         f">= 2): {'met' if len(better) >= 2 else 'missed'}")
        top = max(chat, key=chat.get)
        lines.append(f"- {who}: largest chattering ratio {chat[top]:.3f} ({top}; target <= 1.5): "
                     f"{'met' if chat[top] <= 1.5 else 'missed'}")
    return "\n".join(lines)


def main() -> None:
    from armbench.core.files import write_text_atomically
    from armbench.core.scenarios import SCENARIOS

    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--robots", nargs="+", default=["puma560", "prob"], choices=["puma560", "prob"])
    p.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=list(SCENARIOS),
                   help="evaluation scenarios (default: all)")
    p.add_argument("--timesteps", type=int, help="training budget per agent (default: the quick profile's)")
    p.add_argument("--algo", default="sac", choices=["sac", "td3", "ppo"])
    p.add_argument("--bases", nargs="+", default=["ctc-pd", "smc"], help="bases of the residual agents")
    p.add_argument("--no-pure", dest="pure", action="store_false", help="no pure RL agent")
    p.add_argument("--models", nargs="+", default=["best"], choices=["best", "final"],
                   help="which model of each run to evaluate (default: the selected best_model.zip)")
    p.add_argument("--episodes", type=int, default=10, help="evaluation seeds per scenario (default 10, >= 10)")
    p.add_argument("--seed-start", type=int, default=EVALUATE_SEED_START, help="first evaluation seed")
    p.add_argument("--seed", type=int, default=0, help="training seed")
    p.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                   help="hyperparameter overrides of every run, e.g. learning_starts=300 eval_freq=1000")
    p.add_argument("--config", nargs="*", default=[], metavar="KEY=VALUE",
                   help="TrainConfig fields of every run, e.g. gate=0.01 gate_integral_time=0 reward=quadratic")
    p.add_argument("--out", default="runs/bench_residual", help="run folders and results (default runs/bench_residual)")
    args = p.parse_args()
    if args.episodes < 10:
        p.error("--episodes must be >= 10 (the benchmark's paired confidence intervals)")
    overrides, config = {}, {}
    for option, items, into in (("--set", args.set, overrides), ("--config", args.config, config)):
        for item in items:
            key, sep, value = item.partition("=")
            if not sep:
                p.error(f"{option} {item!r}: expected KEY=VALUE")
            into[key] = _value(value)
    out = Path(args.out)
    t0 = time.time()
    results: list[dict[str, Any]] = []
    for robot in args.robots:
        for base in [*args.bases, *(["none"] if args.pure else [])]:
            run, wall = train_agent(robot, base, args.algo, out, args.timesteps, args.seed, overrides, config)
            label = f"{args.algo}+{base}" if base != "none" else f"pure {args.algo}"
            for which in args.models:
                cells = evaluate_run(run, which, args.scenarios, args.episodes, args.seed_start)
                results.append({"robot": robot, "base": base, "label": label, "which": which, "run": str(run),
                                "train_wall_s": wall, "scenarios": cells})
                print(f"{robot} {label} ({which}): trained in {wall / 60:.1f} min, evaluated "
                      f"({(time.time() - t0) / 60:.1f} min so far)", flush=True)
    head = (f"PyBullet plant, {args.algo.upper()} (quick profile, timesteps {args.timesteps or 'profile'}, seed "
            f"{args.seed}, overrides {overrides or 'none'}, config {config or 'defaults'}); evaluation seeds "
            f"{args.seed_start}–"
            f"{args.seed_start + args.episodes - 1}; mean ± 95% CI (Student t) over the seeds")
    text = head + "\n\n" + table(results) + "\n\nTargets:\n\n" + verdicts(results)
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomically(out / "results.json", json.dumps(results, indent=1))
    write_text_atomically(out / "report.md", text + "\n")
    print()
    print(text)
    print(f"\nwall time {(time.time() - t0) / 60:.1f} min; {out / 'report.md'}, {out / 'results.json'}")


if __name__ == "__main__":
    main()
