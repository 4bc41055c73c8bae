"""The residual benchmark: residual SAC on ctc-pd versus ctc-pd alone, and pure SAC, on both robots.

For each robot (PyBullet plant, scenario "uncertainty+payload", quick profile): train residual SAC on ctc-pd and
pure SAC (seed 0, the quick budget), then run the trained agents (final model.zip and best_model.zip) and ctc-pd
alone on 10 evaluation seeds 95000–95009 (held out from training, whose seeds are in [0, 80000), and from the
best-model selection on 90000–90009). Prints the RMS tracking error (all joints, rad) as mean and 95% CI
(Student t over the seeds) and the paired relative reduction 1 − RMS_agent/RMS_ctc-pd with its CI. Target: a
reduction ≥ 20% for residual SAC.

The four trainings (robot × agent) run as parallel processes (``--jobs``; one torch thread each). Every training is
resumable: re-running the command continues unfinished runs and skips finished ones (``--out`` keeps them).

    .venv/bin/python benchmarks/bench_residual.py            # 4 trainings in parallel: ~20 min on 2 free cores
    .venv/bin/python benchmarks/bench_residual.py --robots puma560 --timesteps 20000 --out runs/bench_small
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import time
from pathlib import Path

SCENARIO = "uncertainty+payload"
BASE = "ctc-pd"


AGENTS = {"residual-sac": BASE, "pure-sac": "none"}


def run_agent(robot: str, name: str, out: str, timesteps: int | None, episodes: int, seed_start: int,
              from_checkpoint: bool = False) -> dict:
    """Train agent ``name`` of ``robot`` (resumable), evaluate it (final and best model) on the evaluation seeds,
    and ctc-pd alone for the residual agent; returns and writes ``<out>/<robot>/<name>/results.json``.

    ``from_checkpoint``: no training; evaluate the run's latest checkpoint (an unfinished run) instead of model.zip.
    """
    from armbench.agents import TrainConfig, load_agent, train
    from armbench.agents.evaluation import evaluate, plot_episode
    from armbench.agents.training import latest_checkpoint
    from armbench.core.files import write_text_atomically

    cfg = TrainConfig(robot=robot, base=AGENTS[name], algo="sac", scenario=SCENARIO, timesteps=timesteps, seed=0,
                      profile="quick", backend="pybullet")
    run = Path(out) / robot / name
    wall_file = run / "wall_seconds.json"
    t0 = time.time()
    if not from_checkpoint:
        train(cfg, run, resume=True, progress=False)
        wall = json.loads(wall_file.read_text())["seconds"] if wall_file.is_file() else 0.0
        wall += time.time() - t0  # a resumed or skipped run adds its own time
        write_text_atomically(wall_file, json.dumps({"seconds": wall}))
        final = run / "model.zip"
    else:
        ckpt = latest_checkpoint(run)
        if ckpt is None:
            raise ValueError(f"{run}: no checkpoint to evaluate")
        final = ckpt[1]
        # config.yaml is written when training starts: wall ≈ the checkpoint's time − that
        wall = final.stat().st_mtime - (run / "config.yaml").stat().st_mtime
    from stable_baselines3.common.save_util import load_from_zip_file

    steps = int(load_from_zip_file(final, load_data=True)[0]["num_timesteps"])
    entry: dict = {"robot": robot, "name": name, "train_wall_s": wall, "timesteps": steps,
                   "checkpoint": from_checkpoint, "seeds": list(range(seed_start, seed_start + episodes))}
    for which in ("model.zip", "best_model.zip"):
        path = final if which == "model.zip" else run / which
        ev = evaluate(load_agent(path), episodes=episodes, seed_start=seed_start)
        entry[which] = [float(v) for v in ev.values("agent")]
        entry[which + ":diverged"] = sum(r.diverged for r in ev.records["agent"])
        if "base" in ev.records:
            entry["base_rms"] = [float(v) for v in ev.values("base")]
        if which == "model.zip":
            plot_episode(ev, run / "tracking.png")
    write_text_atomically(run / "results.json", json.dumps(entry, indent=2))
    return entry


def base_alone(robot: str, episodes: int, seed_start: int) -> list[float]:
    """RMS error of ctc-pd alone on the evaluation seeds (default gains, same env as the residual agent's)."""
    from armbench.baselines import attach_controller, make_controller
    from armbench.core.episodes import record_episode
    from armbench.core.metrics import summarize
    from armbench.envs.scenarios import make_scenario_env

    env = make_scenario_env(robot, SCENARIO, backend="pybullet", control_dt=0.01)
    attach_controller(make_controller(BASE, env.unwrapped.controller_model()), env)
    out = []
    for seed in range(seed_start, seed_start + episodes):
        rec = record_episode(env, None, seed=seed)
        out.append(float(summarize(rec.t, rec.e, rec.tau)["rms_overall"]))
    env.close()
    return out


def table(entries: list[dict], bases: dict[str, list[float]]) -> str:
    from armbench.agents.evaluation import mean_ci95, paired_reduction

    lines = ["| robot | controller | RMS error, rad (mean ± 95% CI) | reduction vs ctc-pd (paired, ± 95% CI) | "
             "training: steps, wall |", "|---|---|---|---|---|"]
    for robot, base in bases.items():
        m, h = mean_ci95(base)
        lines.append(f"| {robot} | ctc-pd alone | {m:.4f} ± {h:.2g} | — | — |")
        for entry in (e for e in entries if e["robot"] == robot):
            for which in ("model.zip", "best_model.zip"):
                m, h = mean_ci95(entry[which])
                r, rh = paired_reduction(entry[which], base)
                div = entry[which + ":diverged"]
                label = f"{entry['name']} ({'final' if which == 'model.zip' else 'best on AGENT_EVAL_SEEDS'})"
                if which == "model.zip" and entry.get("checkpoint"):
                    label = f"{entry['name']} (checkpoint)"
                lines.append(f"| {robot} | {label} | {m:.4f} ± {h:.2g} | {100 * r:+.1f}% ± {100 * rh:.2g}%"
                             f"{f' ({div} diverged)' if div else ''} | {entry['timesteps']}, "
                             f"{entry['train_wall_s'] / 60:.1f} min |")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--robots", nargs="+", default=["puma560", "prob"], choices=["puma560", "prob"])
    p.add_argument("--timesteps", type=int, help="training budget (default: the quick profile's)")
    p.add_argument("--episodes", type=int, default=10, help="evaluation seeds (default 10)")
    p.add_argument("--seed-start", type=int, default=95_000, help="first evaluation seed (default 95000)")
    p.add_argument("--agents", nargs="+", default=list(AGENTS), choices=list(AGENTS))
    p.add_argument("--jobs", type=int, default=4, help="trainings in parallel (default 4: one per robot × agent)")
    p.add_argument("--out", default="runs/bench_residual", help="run folders (default runs/bench_residual)")
    p.add_argument("--from-checkpoints", action="store_true",
                   help="no training: evaluate each run's latest checkpoint (unfinished runs)")
    args = p.parse_args()
    t0 = time.time()
    jobs = [(r, a, args.out, args.timesteps, args.episodes, args.seed_start, args.from_checkpoints)
            for r in args.robots for a in args.agents]
    if args.jobs > 1 and len(jobs) > 1:
        with mp.get_context("spawn").Pool(min(args.jobs, len(jobs))) as pool:
            entries = pool.starmap(run_agent, jobs)
    else:
        entries = [run_agent(*j) for j in jobs]
    bases = {}
    for robot in args.robots:
        found = [e["base_rms"] for e in entries if e["robot"] == robot and "base_rms" in e]
        bases[robot] = found[0] if found else base_alone(robot, args.episodes, args.seed_start)
    print(f"scenario {SCENARIO}, PyBullet, quick profile, SAC seed 0; evaluation seeds "
          f"{args.seed_start}–{args.seed_start + args.episodes - 1}\n")
    print(table(entries, bases))
    print(f"\nwall time {(time.time() - t0) / 60:.1f} min")


if __name__ == "__main__":
    main()
