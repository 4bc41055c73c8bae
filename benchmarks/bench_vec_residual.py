"""PPO on the batched residual env, and its sim-to-sim transfer to PyBullet.

Trains a PPO residual agent (SB3, MlpPolicy, the quick profile's PPO hyperparameters of
``agents/hyperparameters.yaml`` with a short rollout ``--n-steps`` per arm and a large ``--batch-size``) over the
``--base`` (default ctc-pd) on ``--arms`` arms of :func:`armbench.agents.vec_residual.make_vec_residual_env` (the
analytic URDF plant, compiled batch step) for ``--timesteps`` agent steps (summed over the arms). The model is
built by :func:`armbench.agents.training.build_model`, whose ``init_output_scale: 0`` zeroes the actor's output
layer: the untrained deterministic action is exactly 0, i.e. the untrained agent is exactly its base (checked
before training). A vector env has one scenario for all its arms, so a mixture ``--train-scenario a|b`` (default
``nominal|constant``) runs one batched env per scenario side by side
(:class:`~armbench.agents.vec_env.MixtureVecEnv`, the arms split evenly): every rollout holds every scenario. The
residual agents' usual mixture with ``payload`` or ``uncertainty`` cannot be built: the vector env refuses plant
disturbances with backend options. Training starts with the arms spread over the episode
(:class:`~armbench.agents.vec_env.StaggeredStart`; ``--no-stagger``: all at its start), so that each short rollout
holds every phase of the task. The reward is ``--reward`` (default ``log-relative``: the base
scores about 0 per step, which is what lets PPO's critic resolve the residual's effect; docs/agents.md).

Then the deterministic policy and its base alone (action 0) run on ``--episodes`` evaluation seeds from
:data:`armbench.core.seeds.EVALUATE_SEED_START` (held out from training, whose resets are seeded from
``--seed`` · ``--arms`` on) for every scenario of ``--scenarios``, (a) on the batched env itself (arm i seeded
95 000 + i) and (b) on PyBullet through the single ``make_residual_env(..., backend="pybullet")`` (the same seeds).
Per scenario and plant: the RMS tracking error over the episode (all joints, mrad; a diverged episode's remaining
steps at π/2 rad, as :func:`armbench.agents.evaluation.episode_rms`) mean ± 95 % CI (Student t), the paired ratio
RMS_agent / RMS_base (per seed, then mean ± CI; < 1: the agent is better) and the transfer gap, the per-seed
PyBullet ratio minus the batched ratio (mean ± CI; 0: the batched plant's gain transfers). A scenario the vector
env refuses is evaluated on PyBullet only.

Prints the training throughput (arm-steps/s, PPO updates included, the staggered start's warm-up not) and the
table; writes ``<out>/model.zip`` and ``<out>/results.json`` (every per-seed value). Deterministic scenarios
(nominal, constant, payload: no random draw) give the same episode on every seed, hence a zero CI.

    .venv/bin/python benchmarks/bench_vec_residual.py
    .venv/bin/python benchmarks/bench_vec_residual.py --arms 64 --timesteps 20000 --episodes 10 --out runs/tiny
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np
from armbench.core.files import write_atomically, write_json_atomically
from armbench.core.seeds import EVALUATE_SEED_START, TRAIN_SEED_END

ROBOT = "puma560"


def _args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--robot", default=ROBOT, choices=["puma560", "prob"])
    p.add_argument("--base", default="ctc-pd", help="a base with a batched form (pd, pid, ctc-pd, ctc-pid)")
    p.add_argument("--arms", type=int, default=256, help="parallel arms of the batched env")
    p.add_argument("--timesteps", type=int, default=600_000, help="training budget, agent steps over all arms")
    p.add_argument("--train-scenario", default="nominal|constant",
                   help="the training scenario, or a|b|…: the arms split evenly among them (one batched env each)")
    p.add_argument("--scenarios", nargs="+", default=["nominal", "constant", "payload"],
                   help="evaluation scenarios")
    p.add_argument("--episodes", type=int, default=10, help="evaluation seeds per scenario (>= 10 for the report)")
    p.add_argument("--reward", default="log-relative", choices=["log", "log-relative"],
                   help="training reward (agents.vec_residual): log, or log-relative (default: the log reward plus "
                        "the base's own log cost at the same step, so the base scores 0)")
    p.add_argument("--gamma", type=float, default=None, help="PPO's discount (default: the profile's)")
    p.add_argument("--n-steps", type=int, default=16, help="PPO rollout length per arm")
    p.add_argument("--batch-size", type=int, default=1024, help="PPO minibatch size")
    p.add_argument("--seed", type=int, default=0, help="SB3's seed; training resets are seeded seed·arms + i")
    p.add_argument("--no-stagger", action="store_true",
                   help="start every training arm at the episode's start (default: spread over the episode)")
    p.add_argument("--no-pybullet", action="store_true", help="skip the PyBullet transfer evaluation")
    p.add_argument("--out", default="runs/bench_vec_residual")
    args = p.parse_args(argv)
    for name in ("arms", "timesteps", "episodes", "n_steps", "batch_size"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    if args.seed < 0 or (args.seed + 1) * args.arms > TRAIN_SEED_END:
        p.error(f"--seed {args.seed}: the training seeds seed·arms … (seed+1)·arms − 1 must lie in "
                f"[0, {TRAIN_SEED_END})")
    return args


def train(args: argparse.Namespace) -> tuple[Any, dict[str, Any]]:
    """The trained PPO model and the training figures (wall s, arm-steps/s, the untrained-action check)."""
    import torch
    from armbench.agents.config import TrainConfig
    from armbench.agents.training import build_model
    from armbench.agents.vec_env import MixtureVecEnv, SB3VecEnv, StaggeredStart
    from armbench.agents.vec_residual import make_vec_residual_env

    cfg = TrainConfig(robot=args.robot, base=args.base, algo="ppo", scenario=args.train_scenario,
                      timesteps=args.timesteps, seed=args.seed, profile="quick", backend="analytic",
                      overrides={"n_steps": args.n_steps, "batch_size": args.batch_size}
                      | ({} if args.gamma is None else {"gamma": args.gamma}))
    hp = cfg.hyperparameters
    torch.set_num_threads(int(hp.get("torch_threads", 1)))
    scenarios = args.train_scenario.split("|")
    if args.arms % len(scenarios):
        raise ValueError(f"--arms {args.arms} must be a multiple of the {len(scenarios)} training scenarios")
    parts = []
    for scenario in scenarios:  # one batched env per scenario, side by side: a mixture in every rollout
        sb3 = SB3VecEnv(make_vec_residual_env(args.robot, scenario, args.arms // len(scenarios), base=args.base,
                                              reward=args.reward), info_keys=())
        parts.append(sb3 if args.no_stagger else StaggeredStart(sb3))
    venv = MixtureVecEnv(parts)
    model = build_model(cfg, venv)
    venv.seed(args.seed * args.arms)
    untrained = model.predict(venv.reset(), deterministic=True)[0]
    if np.any(untrained != 0.0):
        raise RuntimeError(f"the untrained policy's action is not 0 (max |a| = {np.max(np.abs(untrained))})")
    venv.seed(args.seed * args.arms)  # learn() resets again: the same training seeds
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.timesteps, progress_bar=False)
    warmup = sum(getattr(p, "warmup_seconds", 0.0) for p in parts)
    wall = time.perf_counter() - t0 - warmup
    venv.close()
    return model, {"wall_s": wall, "warmup_s": warmup, "agent_steps": int(model.num_timesteps),
                   "arm_steps_per_s": model.num_timesteps / wall, "untrained_action_zero": True,
                   "hyperparameters": {k: v for k, v in hp.items() if k != "policy_kwargs"}
                   | {"policy_kwargs": str(hp.get("policy_kwargs"))}}


def evaluate_batched(model: Any, args: argparse.Namespace, scenario: str, seeds: list[int]) -> dict[str, Any]:
    """One episode per seed on the batched env (arm i: seeds[i]) for the agent and the base alone; per-seed RMS
    (rad) and divergence, or the vector env's refusal."""
    from armbench.agents.evaluation import rms_with_divergence
    from armbench.agents.vec_residual import make_vec_residual_env

    try:
        env = make_vec_residual_env(args.robot, scenario, len(seeds), base=args.base)
    except ValueError as exc:
        return {"refused": str(exc)}
    inner = env.unwrapped
    active = np.asarray(inner.active)
    n, k = inner.episode_steps, active.size
    out: dict[str, Any] = {}
    for who in ("agent", "base"):
        obs, _ = env.reset(seed=seeds[0])  # arm i: seeds[0] + i
        total, steps = np.zeros(len(seeds)), np.zeros(len(seeds), dtype=np.int64)
        done, diverged = np.zeros(len(seeds), dtype=bool), np.zeros(len(seeds), dtype=bool)
        zero = np.zeros(env.action_space.shape, dtype=np.float32)
        while not done.all():
            a = model.predict(obs, deterministic=True)[0] if who == "agent" else zero
            obs, _, te, tr, info = env.step(a)
            live = ~done
            e = np.asarray(info["tracking_error"])[:, active]
            total[live] += np.sum(e * e, axis=1)[live]
            steps[live] += 1
            diverged |= live & te
            done |= te | tr
        out[who] = {"rms": rms_with_divergence(total, steps, diverged, n, k).tolist(),
                    "diverged": int(diverged.sum())}
    env.close()
    return out


def evaluate_pybullet(model: Any, args: argparse.Namespace, scenario: str, seeds: list[int]) -> dict[str, Any]:
    """One episode per seed on the single PyBullet residual env for the agent and the base alone."""
    from armbench.agents.evaluation import episode_rms
    from armbench.agents.residual import make_residual_env

    env = make_residual_env(args.robot, scenario, args.base, backend="pybullet")

    def act(obs: np.ndarray) -> np.ndarray:
        return model.predict(obs, deterministic=True)[0]

    out: dict[str, Any] = {}
    for who, policy in (("agent", act), ("base", None)):
        runs = [episode_rms(env, policy, seed) for seed in seeds]
        out[who] = {"rms": [r[0] for r in runs], "diverged": int(sum(r[2] for r in runs))}
    env.close()
    return out


def _ci(x: list[float] | np.ndarray, scale: float = 1.0, fmt: str = ".4g") -> str:
    from armbench.agents.evaluation import mean_ci95

    m, h = mean_ci95([scale * v for v in x])
    return f"{m:{fmt}} ± {h:.2g}"


def _ratio(cell: dict[str, Any]) -> np.ndarray:
    return np.asarray(cell["agent"]["rms"]) / np.asarray(cell["base"]["rms"])


def table(results: dict[str, Any]) -> str:
    """The markdown table of the per-scenario results of :func:`main`."""
    lines = ["| scenario | plant | base RMS, mrad | agent RMS, mrad | agent / base (paired) | diverged (agent, base) | "
             "transfer gap (PyBullet − batched ratio) |", "|---|---|---|---|---|---|---|"]
    for scenario, cells in results.items():
        batched, pyb = cells.get("batched"), cells.get("pybullet")
        gap = "—"
        if batched and pyb and "refused" not in batched:
            gap = _ci(_ratio(pyb) - _ratio(batched), fmt=".3g")
        for plant, cell in (("batched URDF", batched), ("PyBullet", pyb)):
            if cell is None:
                continue
            if "refused" in cell:
                lines.append(f"| {scenario} | {plant} | refused by the vector env | — | — | — | — |")
                continue
            div = f"{cell['agent']['diverged']}, {cell['base']['diverged']}"
            lines.append(f"| {scenario} | {plant} | {_ci(cell['base']['rms'], 1e3)} | {_ci(cell['agent']['rms'], 1e3)} "
                         f"| {_ci(_ratio(cell), fmt='.3f')} | {div} | {gap if plant == 'PyBullet' else ''} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = _args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(f"training PPO on {args.arms} batched arms ({args.robot}, base {args.base}, scenario "
          f"{args.train_scenario}) for {args.timesteps} agent steps ...", flush=True)
    model, training = train(args)
    print(f"training: {training['agent_steps']} agent steps in {training['wall_s']:.1f} s = "
          f"{training['arm_steps_per_s']:.0f} arm-steps/s (PPO updates included; the staggered start's "
          f"{training['warmup_s']:.1f} s not)", flush=True)
    write_atomically(out / "model.zip", model.save)
    seeds = list(range(EVALUATE_SEED_START, EVALUATE_SEED_START + args.episodes))
    results: dict[str, Any] = {}
    for scenario in args.scenarios:
        t0 = time.perf_counter()
        results[scenario] = {"batched": evaluate_batched(model, args, scenario, seeds)}
        if not args.no_pybullet:
            results[scenario]["pybullet"] = evaluate_pybullet(model, args, scenario, seeds)
        print(f"evaluated {scenario} in {time.perf_counter() - t0:.1f} s", flush=True)
    report = table(results)
    print(report)
    doc = {"config": vars(args), "seeds": seeds, "training": training, "results": results, "table": report}
    write_json_atomically(out / "results.json", doc)
    print(f"wrote {out / 'model.zip'} and {out / 'results.json'}")
    return doc


if __name__ == "__main__":
    main()
