"""``armbench train`` and ``armbench evaluate`` (argument definitions; heavy imports happen in the handlers).

Bad inputs raise :class:`~armbench.core.errors.UsageError` (or the ``ValueError`` of a validating layer) before any
work starts; ``armbench``'s error boundary prints them as one line (exit code 2)."""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

from armbench.core.errors import (
    UsageError,
    int_at_least,
    non_negative_float,
    non_negative_int,
    one_line,
    positive_float,
    positive_int,
    unit_fraction,
    yaml_problem,
)
from armbench.core.seeds import EVALUATE_SEED_START, STUDY_EVAL_SEED0


def _gate(text: str) -> float | str:
    """``--gate``: ``auto`` or a finite number > 0 (rad)."""
    return "auto" if text == "auto" else positive_float(text)


def _parse_gains(text: str | None, robot: str | None, base: str | None) -> dict[str, Any] | None:
    """``--gains``: a YAML file (a gains mapping, a robot → controller → gains table, or the ``gains.yaml`` of
    ``armbench tune``, whose robot and controller must be the run's) or ``"kp=30,kv=4"``; list values as
    ``kp=[1,2,3,4,5,6]`` in YAML only. ``UsageError`` for a missing file, a file that cannot be read or parsed, or
    one that holds no mapping."""
    if text is None:
        return None
    from pathlib import Path

    import yaml

    path = Path(text)
    if path.is_file():
        data = _read_yaml(path, f"--gains file {text}")
        if isinstance(data, dict) and isinstance(data.get("gains"), dict) and "controller" in data:
            data = _tuned_gains(data, text, robot, base)  # a gains.yaml written by armbench tune
        if isinstance(data, dict) and robot in data and isinstance(data[robot], dict):
            data = data[robot]
        if isinstance(data, dict) and base in data and isinstance(data[base], dict):
            data = data[base]
        if not isinstance(data, dict):
            raise UsageError(f"--gains file {text}: expected a mapping of gain name -> value, got {_kind(data)}")
        bad = [k for k in data if not isinstance(k, str)]
        if bad:
            raise UsageError(f"--gains file {text}: expected gain names as keys, got {bad[0]!r}")
        return data
    if path.is_dir():
        raise UsageError(f"--gains {text}: expected a YAML file or name=value pairs like 'kp=30,kv=4', "
                         "but it is a folder")
    if "=" not in text:
        raise UsageError(f"--gains {text}: no such file (expected a YAML file or name=value pairs like "
                         "'kp=30,kv=4')")
    out: dict[str, Any] = {}
    for part in text.split(","):
        key, sep, value = part.partition("=")
        if not sep or not key.strip():
            raise UsageError(f"--gains {text!r}: expected a YAML file or name=value pairs like 'kp=30,kv=4'")
        try:
            out[key.strip()] = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            raise UsageError(f"--gains {text!r}: the value of {key.strip()!r} is not a YAML value "
                             f"({yaml_problem(exc)})") from None
    return out


def _tuned_gains(doc: dict[str, Any], text: str, robot: str | None, base: str | None) -> dict[str, Any]:
    """The gains of an ``armbench tune`` document, checked to be for the run's robot and base controller."""
    from armbench.agents.config import TrainConfig

    defaults = {f.name: f.default for f in dataclasses.fields(TrainConfig)}
    for key, given in (("robot", robot or defaults["robot"]), ("controller", base or defaults["base"])):
        if key in doc and doc[key] != given:
            option = "--robot" if key == "robot" else "--base"
            raise UsageError(f"--gains file {text}: tuned for {key} {doc[key]!r}, but {option} is {given!r}")
    return doc["gains"]


def _kind(data: Any) -> str:
    """How a parsed YAML document is described in a message: "an empty file", "a list", …"""
    if data is None:
        return "an empty file"
    if isinstance(data, dict) and not data:
        return "an empty mapping"
    return f"a {type(data).__name__} ({str(data)[:40]!r})"


def _read_yaml(path: Any, what: str) -> Any:
    """The parsed YAML file ``path``; ``UsageError`` starting with ``what`` if it cannot be read or parsed."""
    import yaml

    try:
        return yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise UsageError(f"{what}: cannot be read ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise UsageError(f"{what}: expected a UTF-8 YAML file, got binary data") from None
    except yaml.YAMLError as exc:
        raise UsageError(f"{what}: malformed YAML ({yaml_problem(exc)})") from None


def _run_config(run: Any, option: str) -> dict[str, Any]:
    """The ``config`` mapping of run folder ``run``'s ``config.yaml``, checked to build a ``TrainConfig``;
    ``UsageError`` naming ``option`` and the file otherwise."""
    from armbench.agents.config import TrainConfig

    path = run / "config.yaml"
    if not path.is_file():
        raise UsageError(f"{option} {run}: expected an armbench train run folder, but it has no config.yaml")
    doc = _read_yaml(path, f"{option}: {path}")
    if not isinstance(doc, dict) or not isinstance(doc.get("config"), dict):
        raise UsageError(f"{option}: {path}: expected the mapping armbench train writes (with a 'config' "
                         f"mapping), got {_kind(doc)}")
    try:
        TrainConfig.from_dict(doc["config"])
    except (TypeError, ValueError) as exc:  # TypeError: a key of the wrong kind for the dataclass
        raise UsageError(f"{option}: {path}: not a valid run configuration: {one_line(str(exc))}") from None
    return doc["config"]


def _check_vecnormalize(path: Any, option: str) -> None:
    """``UsageError`` naming ``option`` and ``path`` unless ``path`` unpickles to VecNormalize statistics (a missing
    file is left to :func:`~armbench.agents.loading.load_agent`, which explains it)."""
    import pickle

    if not path.is_file():
        return
    try:
        with open(path, "rb") as f:
            obj = pickle.load(f)
    except OSError as exc:
        raise UsageError(f"{option}: {path} cannot be read ({exc.strerror or exc})") from None
    # only pickle.load runs here, so any of these means: the file is damaged (truncated, not a pickle, foreign)
    except (EOFError, pickle.UnpicklingError, ValueError, TypeError, AttributeError, ImportError, IndexError,
            KeyError) as exc:
        raise UsageError(f"{option}: {path} is truncated or not a VecNormalize pickle "
                         f"({type(exc).__name__}: {one_line(str(exc))[:80]})") from None
    if not hasattr(getattr(obj, "obs_rms", None), "mean"):
        raise UsageError(f"{option}: {path} holds a {type(obj).__name__}, expected VecNormalize statistics")


def _train(args: argparse.Namespace) -> int:
    """``armbench train``: check the inputs and the run folder, then train."""
    import sys
    from pathlib import Path

    from armbench.agents.config import TrainConfig
    from armbench.agents.training import TrainingInterrupted, check_batched_scenarios, make_env, train
    from armbench.core.files import check_output_dir

    given = {f.name: getattr(args, f.name) for f in dataclasses.fields(TrainConfig)
             if getattr(args, f.name, None) is not None}
    given.pop("gains", None)
    gains = _parse_gains(args.gains, args.robot, args.base)
    if gains is not None:
        given["gains"] = gains
    if not args.out.strip():
        raise UsageError(f"--out: expected a folder path, got {args.out!r}")
    out = Path(args.out)
    saved = _run_config(out, "--out") if (out / "config.yaml").is_file() else None  # a run already there
    if args.resume and saved is not None:
        cfg = TrainConfig.from_dict({**saved, **given})  # train() refuses a config that differs from the saved one
    else:
        cfg = TrainConfig(**given)
    check_output_dir(out)
    if cfg.backend == "batched":  # a scenario the vector env cannot run: refused before the run folder is made
        check_batched_scenarios(cfg)
    elif cfg.n_envs > 1:  # a bad base or gain would otherwise fail inside the subprocesses: build one env here
        make_env(cfg).close()
    try:
        run = train(cfg, out, resume=args.resume, progress=not args.quiet)
    except TrainingInterrupted as exc:
        print(f"armbench train: {exc}", file=sys.stderr)
        return 130
    print(f"run folder: {run} (model.zip, vecnormalize.pkl, config.yaml, best_model.zip, checkpoints/; TensorBoard: "
          f"tensorboard --logdir {Path(run) / 'tb'})")
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    """``armbench evaluate``: check the model's files and the output folder, then evaluate."""
    from pathlib import Path

    from armbench.agents.config import mixture_parts
    from armbench.core.files import check_output_dir, write_text_atomically

    if not str(args.model).strip():
        raise UsageError("--model: expected a run folder or a model .zip, got ''")
    if args.scenario is not None:
        try:
            mixture_parts(args.scenario)
        except ValueError as exc:
            raise UsageError(f"--scenario: {exc}") from None
    out = check_output_dir(args.out) if args.out is not None else None
    from armbench.agents.loading import _files

    try:
        _, vecnormalize, run = _files(Path(args.model))
    except ValueError as exc:  # names the path: a folder without model.zip, a file that is no model
        raise UsageError(f"--model {exc}" if str(exc).startswith(str(args.model)) else f"--model: {exc}") from None
    _run_config(run, "--model")
    _check_vecnormalize(vecnormalize, "--model")
    if out is None:
        out = check_output_dir(run / "evaluation", "--out (default <run>/evaluation)")

    from armbench.agents.evaluation import evaluate, metrics_table, plot_episode
    from armbench.agents.loading import load_agent

    agent = load_agent(args.model)
    if args.robot is not None:  # an explicit robot must be the model's (ValueError naming both otherwise)
        agent.check_env(agent.make_env(robot=args.robot, scenario=args.scenario, backend=args.backend))
    ev = evaluate(agent, scenario=args.scenario, episodes=args.episodes, seed_start=args.seed_start,
                  backend=args.backend, progress=not args.quiet)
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
    train.add_argument("--scenario", help="training scenario (armbench.core.scenarios; '+' joins disturbances into "
                                          "one scenario, '|' makes a mixture: each episode draws one part); "
                                          "default nominal|constant|uncertainty|payload|uncertainty+payload; "
                                          "batched: nominal|constant|uncertainty")
    train.add_argument("--timesteps", type=positive_int, help="agent steps (default: the profile's budget)")
    train.add_argument("--seed", type=non_negative_int, help="run seed (default 0)")
    train.add_argument("--n-envs", dest="n_envs", type=positive_int,
                       help="parallel envs (SubprocVecEnv if > 1; default 1); with --backend batched the number of "
                            "arms, split evenly among the mixture's parts (e.g. 256)")
    train.add_argument("--profile", choices=["quick", "full"], help="hyperparameter profile (default quick)")
    train.add_argument("--backend", choices=["pybullet", "analytic", "batched"],
                       help="plant (default pybullet); batched: PPO on --n-envs arms of the native batched env (the "
                            "analytic URDF plant in one process; bases pd, pid, ctc-pd, ctc-pid; no payload or "
                            "uncertainty parts), selected and evaluated on that plant's single env")
    train.add_argument("--model", choices=["plant", "paper"],
                       help="the base controller's model: plant (the plant's own nominal model, default) or paper "
                            "(the seed paper's closed form; on the P-Rob 13-58%% off the plant)")
    train.add_argument("--gains", help="base gains: a YAML file (e.g. from armbench tune) or 'kp=30,kv=4'")
    train.add_argument("--alpha", type=unit_fraction,
                       help="residual bound in (0, 1], fraction of the torque limit (default 0.2; 1 with --base none)")
    train.add_argument("--control-dt", dest="control_dt", type=positive_float,
                       help="agent control period, s (default 0.01)")
    train.add_argument("--residual", choices=["gated", "torque"],
                       help="residual mode: gated (its authority vanishes with the error; default with a base) or "
                            "torque (plain additive; pure RL)")
    train.add_argument("--gate", type=_gate, help="the gated residual's full-authority error: auto (each joint's "
                                                   "from the base's stiffness, default) or rad")
    train.add_argument("--gate-integral-time", dest="gate_integral_time", type=non_negative_float,
                       help="T_i of the gate's integral term, s (default 0.5; 0: the gate sees |e| alone)")
    train.add_argument("--observation", choices=["scaled", "raw"],
                       help="observation: scaled (fixed scales, default) or raw (SI units, VecNormalize)")
    train.add_argument("--reward", choices=["log", "quadratic", "log-relative"],
                       help="tracking reward: log (-log(1 + mean (e/e0)^2), default), quadratic (-100 e^2) or, with "
                            "--backend batched, log-relative (the log reward plus the base's own log cost at that "
                            "step: the base scores 0)")
    train.add_argument("--error-scale", dest="error_scale", type=positive_float,
                       help="e0 of the log reward, rad (default 1e-4)")
    train.add_argument("--out", required=True, help="run folder, e.g. runs/puma-ctc-sac")
    train.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    train.set_defaults(func=_train)

    ev = sub.add_parser(
        "evaluate", help="evaluate a trained agent against its base controller alone",
        description="Run a trained agent and its base alone on the same held-out seeds; print a table of the "
                    "metrics (mean ± 95% CI, paired reduction) and write evaluation.md and tracking.png.")
    ev.add_argument("--model", required=True, help="run folder or model file (model.zip, best_model.zip, checkpoint)")
    ev.add_argument("--episodes", type=int_at_least(2, "an integer >= 2 (a 95% confidence interval needs two)"),
                    default=20, help="episodes, >= 2 (default 20)")
    ev.add_argument("--scenario", help="scenario, or a mixture 'a|b' whose parts the seeds draw (default: the "
                                       "training scenario)")
    ev.add_argument("--backend", choices=["pybullet", "analytic"], help="plant (default: the training one)")
    ev.add_argument("--robot", choices=["puma560", "prob"], help="check the model is this robot's (default: its own)")
    ev.add_argument("--seed-start", dest="seed_start", type=non_negative_int, default=EVALUATE_SEED_START,
                    help=f"first seed (default {EVALUATE_SEED_START}; seeds {EVALUATE_SEED_START}-"
                         f"{STUDY_EVAL_SEED0 - 1} are held out from training and selection)")
    ev.add_argument("--out", help="output folder (default <run>/evaluation)")
    ev.add_argument("--quiet", action="store_true", help="no progress bar")
    ev.set_defaults(func=_evaluate)
