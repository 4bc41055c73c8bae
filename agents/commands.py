"""``armbench train`` and ``armbench evaluate`` (argument definitions; heavy imports happen in the handlers)."""

from __future__ import annotations

import argparse
from typing import Any

from armbench.core.seeds import EVALUATE_SEED_START, STUDY_EVAL_SEED0


def _parse_gains(text: str | None, robot: str | None, base: str | None) -> dict[str, Any] | None:
    """``--gains``: a YAML file (a gains mapping, or ``armbench tune``'s robot → controller → gains) or
    ``"kp=30,kv=4"``; list values as ``kp=[1,2,3,4,5,6]`` in YAML only."""
    if text is None:
        return None
    from pathlib import Path

    import yaml

    if Path(text).is_file():
        data = yaml.safe_load(Path(text).read_text(encoding="utf-8"))
        if isinstance(data, dict) and robot in data and isinstance(data[robot], dict):
            data = data[robot]
        if isinstance(data, dict) and base in data and isinstance(data[base], dict):
            data = data[base]
        if not isinstance(data, dict):
            raise ValueError(f"--gains file {text}: expected a mapping of gain name -> value")
        return data
    out: dict[str, Any] = {}
    for part in text.split(","):
        key, sep, value = part.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"--gains {text!r}: expected a YAML file or name=value pairs like 'kp=30,kv=4'")
        out[key.strip()] = yaml.safe_load(value)
    return out


def _train(args: argparse.Namespace) -> int:
    try:
        return _train_checked(args)
    except ValueError as exc:
        import sys

        print(f"armbench train: error: {exc}", file=sys.stderr)
        return 2


def _train_checked(args: argparse.Namespace) -> int:
    import dataclasses
    import sys
    from pathlib import Path

    from armbench.agents.config import TrainConfig
    from armbench.agents.training import TrainingInterrupted, read_run_config, train

    given = {f.name: getattr(args, f.name) for f in dataclasses.fields(TrainConfig)
             if getattr(args, f.name, None) is not None}
    given.pop("gains", None)
    gains = _parse_gains(args.gains, args.robot, args.base)
    if gains is not None:
        given["gains"] = gains
    if args.resume and (Path(args.out) / "config.yaml").is_file():
        base = read_run_config(Path(args.out))["config"]
        cfg = TrainConfig.from_dict({**base, **given})  # train() refuses a config that differs from the saved one
    else:
        cfg = TrainConfig(**given)
    try:
        run = train(cfg, args.out, resume=args.resume, progress=not args.quiet)
    except TrainingInterrupted as exc:
        print(f"armbench train: {exc}", file=sys.stderr)
        return 130
    print(f"run folder: {run} (model.zip, vecnormalize.pkl, config.yaml, best_model.zip, checkpoints/; TensorBoard: "
          f"tensorboard --logdir {Path(run) / 'tb'})")
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    try:
        return _evaluate_checked(args)
    except ValueError as exc:
        import sys

        print(f"armbench evaluate: error: {exc}", file=sys.stderr)
        return 2


def _evaluate_checked(args: argparse.Namespace) -> int:
    from pathlib import Path

    from armbench.agents.evaluation import evaluate, metrics_table, plot_episode
    from armbench.agents.loading import load_agent
    from armbench.core.files import write_text_atomically

    agent = load_agent(args.model)
    if args.robot is not None:  # an explicit robot must be the model's (ValueError naming both otherwise)
        agent.check_env(agent.make_env(robot=args.robot, scenario=args.scenario, backend=args.backend))
    ev = evaluate(agent, scenario=args.scenario, episodes=args.episodes, seed_start=args.seed_start,
                  backend=args.backend, progress=not args.quiet)
    out = Path(args.out) if args.out else agent.run_dir / "evaluation"
    title = (f"# {agent!r}\n\nscenario {ev.scenario}, backend {ev.backend}, {len(ev.seeds)} episodes, seeds "
             f"{ev.seeds[0]}–{ev.seeds[-1]}; mean ± 95% CI (Student t); reduction = mean over seeds of "
             "1 − agent/base\n\n")
    table = metrics_table(ev)
    write_text_atomically(out / "evaluation.md", title + table + "\n")
    png = plot_episode(ev, out / "tracking.png")
    print(title + table)
    print(f"\nwrote {out / 'evaluation.md'} and {png}")
    return 0


def register(sub: Any) -> None:
    """Add ``train`` and ``evaluate`` to the ``armbench`` subparsers ``sub``."""
    train = sub.add_parser(
        "train", help="train a residual (or pure) RL agent with Stable-Baselines3",
        description="Train SAC/TD3/PPO to add a bounded residual torque to a baseline controller (or, with --base "
                    "none, to drive the arm alone). Writes model.zip, vecnormalize.pkl, config.yaml, best_model.zip, "
                    "checkpoints/ and TensorBoard logs (tb/) into --out (armbench.agents). Ctrl-C saves a "
                    "checkpoint; --resume continues to the same total.")
    train.add_argument("--robot", choices=["puma560", "prob"], help="default puma560")
    train.add_argument("--base", help="base controller (armbench.baselines names) or 'none'; default ctc-pd")
    train.add_argument("--algo", choices=["sac", "td3", "ppo"], help="default sac")
    train.add_argument("--scenario", help="scenario (armbench.core.scenarios; join with '+'); "
                                          "default uncertainty+payload")
    train.add_argument("--timesteps", type=int, help="agent steps (default: the profile's budget)")
    train.add_argument("--seed", type=int, help="run seed (default 0)")
    train.add_argument("--n-envs", dest="n_envs", type=int, help="parallel envs (SubprocVecEnv if > 1; default 1)")
    train.add_argument("--profile", choices=["quick", "full"], help="hyperparameter profile (default quick)")
    train.add_argument("--backend", choices=["pybullet", "analytic"], help="plant (default pybullet)")
    train.add_argument("--model", choices=["plant", "paper"],
                       help="the base controller's model: plant (the plant's own nominal model, default) or paper "
                            "(the seed paper's closed form; on the P-Rob 13-58%% off the plant)")
    train.add_argument("--gains", help="base gains: a YAML file (e.g. from armbench tune) or 'kp=30,kv=4'")
    train.add_argument("--alpha", type=float, help="residual bound, fraction of the torque limit (default 0.2; "
                                                   "1.0 with --base none)")
    train.add_argument("--control-dt", dest="control_dt", type=float, help="agent control period, s (default 0.01)")
    train.add_argument("--out", required=True, help="run folder, e.g. runs/puma-ctc-sac")
    train.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    train.set_defaults(func=_train)

    ev = sub.add_parser(
        "evaluate", help="evaluate a trained agent against its base controller alone",
        description="Run a trained agent and its base alone on the same held-out seeds; print a table of the "
                    "metrics (mean ± 95% CI, paired reduction) and write evaluation.md and tracking.png.")
    ev.add_argument("--model", required=True, help="run folder or model file (model.zip, best_model.zip, checkpoint)")
    ev.add_argument("--episodes", type=int, default=20, help="episodes (default 20)")
    ev.add_argument("--scenario", help="scenario (default: the training scenario)")
    ev.add_argument("--backend", choices=["pybullet", "analytic"], help="plant (default: the training one)")
    ev.add_argument("--robot", choices=["puma560", "prob"], help="check the model is this robot's (default: its own)")
    ev.add_argument("--seed-start", dest="seed_start", type=int, default=EVALUATE_SEED_START,
                    help=f"first seed (default {EVALUATE_SEED_START}; seeds {EVALUATE_SEED_START}-"
                         f"{STUDY_EVAL_SEED0 - 1} are held out from training and selection)")
    ev.add_argument("--out", help="output folder (default <run>/evaluation)")
    ev.add_argument("--quiet", action="store_true", help="no progress bar")
    ev.set_defaults(func=_evaluate)
