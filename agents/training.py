"""Training of residual (and pure) SB3 agents: :func:`train`, resumable and interrupt-safe.

A run folder holds::

    config.yaml            the TrainConfig, the resolved hyperparameters, seed ranges, package versions, status
    model.zip              the final model                    vecnormalize.pkl       its VecNormalize statistics
    best_model.zip         best on AGENT_EVAL_SEEDS (periodic eval)  best_vecnormalize.pkl  the statistics at that time
    checkpoints/           rl_model_<N>_steps.zip (+ _replay_buffer_ and _vecnormalize_ files of the latest one)
    eval/evaluations.npz   SB3's EvalCallback log            tb/                    TensorBoard logs

``train(cfg, out, resume=True)`` continues from the latest checkpoint to the same total (a finished run does
nothing); Ctrl-C saves a checkpoint and raises :class:`TrainingInterrupted`.
"""

from __future__ import annotations

import functools
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from armbench.agents.config import ARMBENCH_KEYS, TrainConfig
from armbench.core.scenarios import EPISODE_SECONDS
from armbench.core.seeds import AGENT_EVAL_SEEDS, TRAIN_SEED_END

CHECKPOINT_PREFIX = "rl_model"
_CKPT_RE = re.compile(rf"^{CHECKPOINT_PREFIX}_(\d+)_steps\.zip$")


class TrainingInterrupted(KeyboardInterrupt):
    """Training stopped by Ctrl-C (or any ``KeyboardInterrupt``) after a checkpoint was saved."""


# -- seeds of the episodes --------------------------------------------------------------------------------------
class EpisodeSeeds(gym.Wrapper):
    """Give every reset a seed from a fixed schedule, whatever seed the caller passes (SB3 passes its own).

    ``seeds=None``: training, episode k of env ``rank`` gets a seed in [0, TRAIN_SEED_END) from
    ``SeedSequence([root, rank, k])`` (never an evaluation seed). A sequence: cycle through it (evaluation).
    """

    def __init__(self, env: gym.Env, root: int = 0, rank: int = 0, start_episode: int = 0,
                 seeds: Sequence[int] | None = None):
        super().__init__(env)
        self.root, self.rank, self.episode = int(root), int(rank), int(start_episode)
        self.seeds = None if seeds is None else [int(s) for s in seeds]

    def next_seed(self) -> int:
        k = self.episode
        self.episode += 1
        if self.seeds is not None:
            return self.seeds[k % len(self.seeds)]
        state = np.random.SeedSequence([self.root, self.rank, k]).generate_state(1)[0]
        return int(state % TRAIN_SEED_END)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        return self.env.reset(seed=self.next_seed(), options=options)


def make_env(cfg: TrainConfig, scenario: str | None = None, backend: str | None = None, robot: str | None = None):
    """The plain ``gym.Env`` of a run: the scenario env wrapped by :class:`ResidualWrapper` as in training."""
    from armbench.agents.residual import make_residual_env

    return make_residual_env(robot or cfg.robot, scenario or cfg.scenario, cfg.base, alpha=cfg.alpha,
                             gains=cfg.gains, model=cfg.model, backend=backend or cfg.backend,
                             control_dt=cfg.control_dt)


def _env_factory(cfg_dict: dict[str, Any], rank: int, start_episode: int, seeds: Sequence[int] | None) -> gym.Env:
    from stable_baselines3.common.monitor import Monitor

    cfg = TrainConfig.from_dict(cfg_dict)
    return Monitor(EpisodeSeeds(make_env(cfg), root=cfg.seed, rank=rank, start_episode=start_episode, seeds=seeds))


def _vec_env(cfg: TrainConfig, n_envs: int, start_episode: int = 0, seeds: Sequence[int] | None = None):
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    fns = [functools.partial(_env_factory, cfg.to_dict(), rank, start_episode, seeds) for rank in range(n_envs)]
    return SubprocVecEnv(fns) if n_envs > 1 else DummyVecEnv(fns)


# -- algorithm --------------------------------------------------------------------------------------------------
def algo_class(algo: str):
    """The SB3 class of ``algo``."""
    from stable_baselines3 import PPO, SAC, TD3

    return {"sac": SAC, "td3": TD3, "ppo": PPO}[algo]


def _sb3_kwargs(cfg: TrainConfig, n_actions: int) -> dict[str, Any]:
    import torch

    hp = cfg.hyperparameters
    kwargs = {k: v for k, v in hp.items() if k not in ARMBENCH_KEYS}
    pk = dict(kwargs.get("policy_kwargs") or {})
    if "activation_fn" in pk:
        acts = {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh}
        if pk["activation_fn"] not in acts:
            raise ValueError(f"activation_fn {pk['activation_fn']!r}; accepted: {list(acts)}")
        pk["activation_fn"] = acts[pk["activation_fn"]]
    kwargs["policy_kwargs"] = pk
    if cfg.algo == "td3":
        from stable_baselines3.common.noise import NormalActionNoise

        sigma = float(hp.get("action_noise", 0.1))
        kwargs["action_noise"] = NormalActionNoise(np.zeros(n_actions), sigma * np.ones(n_actions))
    return kwargs


def actor_output_layer(model: Any) -> Any:
    """The last ``Linear`` of the actor's mean (SAC ``actor.mu``, TD3 ``actor.mu[-2]``, PPO ``action_net``)."""
    import torch

    policy = model.policy
    if hasattr(policy, "action_net"):
        return policy.action_net
    mu = policy.actor.mu
    if isinstance(mu, torch.nn.Linear):
        return mu
    return [m for m in mu.modules() if isinstance(m, torch.nn.Linear)][-1]


def scale_output_layer(model: Any, scale: float) -> None:
    """Multiply the actor's output-layer weights by ``scale`` and zero its bias: the untrained residual ≈ 0."""
    import torch

    if scale == 1.0:
        return
    layer = actor_output_layer(model)
    with torch.no_grad():
        layer.weight.mul_(scale)
        layer.bias.zero_()
    if hasattr(model, "actor_target"):  # TD3: the target actor starts equal to the actor
        model.actor_target.load_state_dict(model.actor.state_dict())


def package_versions() -> dict[str, str]:
    """Versions of the packages a run depends on."""
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": sys.version.split()[0]}
    for name in ("armbench", "stable_baselines3", "torch", "gymnasium", "numpy", "pybullet"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    return out


# -- run folder -------------------------------------------------------------------------------------------------
def write_run_config(run: Path, cfg: TrainConfig, status: dict[str, Any]) -> None:
    """Write ``config.yaml`` (atomically): config, resolved hyperparameters, base gains, seeds, versions, status."""
    import yaml
    from armbench.agents.residual import default_alpha
    from armbench.core.files import to_plain, write_text_atomically

    gains: dict[str, Any] = {}
    if cfg.base != "none":
        from armbench.baselines import default_gains

        gains = {**default_gains(cfg.robot, cfg.base), **dict(cfg.gains or {})}
    data = {
        "config": cfg.to_dict(),
        "resolved": {"total_timesteps": cfg.total_timesteps, "base_gains": gains,
                     "alpha": cfg.alpha if cfg.alpha is not None else default_alpha(cfg.base),
                     "hyperparameters": cfg.hyperparameters},
        "seeds": {"training_resets": f"[0, {TRAIN_SEED_END}) from SeedSequence([seed, env index, episode])",
                  "periodic_evaluation": list(AGENT_EVAL_SEEDS)},
        "versions": package_versions(),
        "status": status,
    }
    write_text_atomically(run / "config.yaml", "# armbench train run (armbench.agents)\n" +
                          yaml.safe_dump(to_plain(data), sort_keys=False))


def read_run_config(run: Path) -> dict[str, Any]:
    """The parsed ``config.yaml`` of run folder ``run`` (``ValueError`` if missing)."""
    import yaml

    path = Path(run) / "config.yaml"
    if not path.is_file():
        raise ValueError(f"{path} not found: not an armbench train run folder (expected config.yaml, model.zip, "
                         "vecnormalize.pkl)")
    return yaml.safe_load(path.read_text(encoding="utf-8"))


def latest_checkpoint(run: Path) -> tuple[int, Path] | None:
    """(timesteps, model path) of the latest checkpoint of ``run``, or ``None``."""
    found = [(int(m.group(1)), p) for p in (Path(run) / "checkpoints").glob("*.zip")
             if (m := _CKPT_RE.match(p.name))]
    return max(found) if found else None


def _ckpt_paths(run: Path, steps: int) -> dict[str, Path]:
    d = Path(run) / "checkpoints"
    return {"model": d / f"{CHECKPOINT_PREFIX}_{steps}_steps.zip",
            "replay": d / f"{CHECKPOINT_PREFIX}_replay_buffer_{steps}_steps.pkl",
            "vecnormalize": d / f"{CHECKPOINT_PREFIX}_vecnormalize_{steps}_steps.pkl"}


def _save_atomically(save: Any, path: Path) -> None:
    """``save(file)`` (an SB3 ``save``, which takes an open binary file) into ``path``, whole or not at all."""
    from armbench.core.files import write_atomically

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            save(fh)

    write_atomically(path, write)


def _save_pickle_atomically(obj: Any, path: Path) -> None:
    """``obj`` pickled into ``path`` (as VecNormalize.save does), whole or not at all."""
    import pickle

    _save_atomically(functools.partial(pickle.dump, obj), path)


def save_checkpoint(run: Path, model: Any) -> int:
    """Save model, replay buffer (off-policy) and VecNormalize at ``model.num_timesteps``; drop older buffers."""
    steps = int(model.num_timesteps)
    paths = _ckpt_paths(run, steps)
    paths["model"].parent.mkdir(parents=True, exist_ok=True)
    _save_atomically(model.save, paths["model"])
    if hasattr(model, "replay_buffer") and model.replay_buffer is not None:
        _save_atomically(model.save_replay_buffer, paths["replay"])
    _save_pickle_atomically(model.get_vec_normalize_env(), paths["vecnormalize"])
    _prune_checkpoints(run, keep=steps)
    return steps


def _prune_checkpoints(run: Path, keep: int) -> None:
    """Keep every checkpoint model (small) but only the latest replay buffer and VecNormalize (the buffer is big)."""
    for p in (Path(run) / "checkpoints").glob(f"{CHECKPOINT_PREFIX}_*_steps.pkl"):
        m = re.search(r"_(\d+)_steps\.pkl$", p.name)
        if m and int(m.group(1)) != keep and "replay_buffer" in p.name:
            p.unlink(missing_ok=True)


def _callbacks(run: Path, cfg: TrainConfig, extra: Sequence[Any]):
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback, EveryNTimesteps
    from stable_baselines3.common.vec_env import VecNormalize

    hp = cfg.hyperparameters

    class Checkpoint(BaseCallback):
        def __init__(self, every: int):
            super().__init__()
            self.every, self.next_at = int(every), None

        def _on_step(self) -> bool:
            if self.next_at is None:
                self.next_at = (self.num_timesteps // self.every + 1) * self.every
            if self.num_timesteps >= self.next_at:
                save_checkpoint(run, self.model)
                self.next_at = (self.num_timesteps // self.every + 1) * self.every
            return True

    class SaveBestVecNormalize(BaseCallback):
        def _on_step(self) -> bool:
            _save_pickle_atomically(self.model.get_vec_normalize_env(), run / "best_vecnormalize.pkl")
            return True

    class EveryMultiple(EveryNTimesteps):
        """Trigger at every multiple of n_steps of the run's total timesteps (so a resumed run keeps the grid)."""

        def _init_callback(self) -> None:
            super()._init_callback()
            self.last_time_trigger = (self.model.num_timesteps // self.n_steps) * self.n_steps

    eval_env = VecNormalize(_vec_env(cfg, 1, seeds=AGENT_EVAL_SEEDS), training=False, norm_obs=True, norm_reward=False,
                            clip_obs=10.0)
    # the save of best_model.zip happens before callback_on_new_best, so both stay in step
    evaluation = EvalCallback(eval_env, n_eval_episodes=len(AGENT_EVAL_SEEDS), eval_freq=1, deterministic=True,
                              best_model_save_path=str(run), log_path=str(run / "eval"),
                              callback_on_new_best=SaveBestVecNormalize(), verbose=0)
    log = run / "eval" / "evaluations.npz"
    if log.is_file():  # resume: keep the earlier evaluations and the best so far
        data = np.load(log)
        evaluation.evaluations_timesteps = data["timesteps"].tolist()
        evaluation.evaluations_results = data["results"].tolist()
        evaluation.evaluations_length = data["ep_lengths"].tolist()
        if len(data["results"]):
            evaluation.best_mean_reward = float(np.max(np.mean(data["results"], axis=1)))
    periodic = EveryMultiple(int(hp["eval_freq"]), evaluation)
    return CallbackList([Checkpoint(int(hp["checkpoint_freq"])), periodic, *extra]), eval_env


def train(cfg: TrainConfig, out: str | Path, resume: bool = False, progress: bool = True,
          callbacks: Sequence[Any] = (), verbose: int = 0) -> Path:
    """Train ``cfg`` into run folder ``out`` and return its path (see the module docstring for the files).

    :param cfg: the run's configuration.
    :param out: run folder (created); a folder holding another run raises ``ValueError`` unless ``resume``.
    :param resume: continue from the latest checkpoint to ``cfg.total_timesteps``; a finished run is left as is.
        The saved config must equal ``cfg`` (``ValueError`` naming the differing keys otherwise).
    :param progress: SB3's progress bar.
    :param callbacks: extra SB3 callbacks (appended after the checkpoint and evaluation callbacks).
    :raises TrainingInterrupted: on ``KeyboardInterrupt``, after saving a checkpoint.
    """
    import torch
    from stable_baselines3.common.vec_env import VecNormalize

    if not isinstance(cfg, TrainConfig):
        raise ValueError(f"cfg must be a TrainConfig, got {type(cfg).__name__}")
    run = Path(out)
    total = cfg.total_timesteps
    hp = cfg.hyperparameters
    cls = algo_class(cfg.algo)
    start_steps = 0
    if (run / "config.yaml").is_file():
        saved = read_run_config(run)
        if not resume:
            raise ValueError(f"{run} already holds a run (config.yaml); pass resume=True (--resume) to continue it "
                             "or choose another --out")
        diff = sorted(k for k, v in cfg.to_dict().items() if saved["config"].get(k) != v)
        if diff:
            raise ValueError(f"resume of {run}: the config differs from the saved one in {diff} (saved: "
                             f"{ {k: saved['config'].get(k) for k in diff} }, given: "
                             f"{ {k: cfg.to_dict()[k] for k in diff} })")
        status = saved.get("status") or {}
        if status.get("finished") and (run / "model.zip").is_file() and int(status.get("num_timesteps", 0)) >= total:
            print(f"{run}: already finished ({status['num_timesteps']} of {total} timesteps); nothing to do")
            return run
    run.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(int(hp.get("torch_threads", 1)))
    ckpt = latest_checkpoint(run) if resume else None
    episode_steps = int(round(EPISODE_SECONDS / cfg.control_dt))
    if ckpt is not None:
        start_steps, path = ckpt
        paths = _ckpt_paths(run, start_steps)
        if not paths["vecnormalize"].is_file():
            raise ValueError(f"resume of {run}: checkpoint {path.name} has no VecNormalize file "
                             f"{paths['vecnormalize'].name}")
        venv = VecNormalize.load(str(paths["vecnormalize"]),
                                 _vec_env(cfg, cfg.n_envs, start_episode=start_steps // (cfg.n_envs * episode_steps)))
        model = cls.load(path, env=venv, device="cpu", tensorboard_log=str(run / "tb"))
        if paths["replay"].is_file() and hasattr(model, "load_replay_buffer"):
            model.load_replay_buffer(paths["replay"])
        print(f"{run}: resuming from {path.name} ({start_steps} of {total} timesteps)")
    else:
        if resume:
            print(f"{run}: no checkpoint to resume from; starting")
        venv = VecNormalize(_vec_env(cfg, cfg.n_envs), norm_obs=True, norm_reward=bool(hp.get("norm_reward", True)),
                            gamma=float(hp.get("gamma", 0.99)), clip_obs=10.0)
        model = cls("MlpPolicy", venv, seed=cfg.seed, device="cpu", tensorboard_log=str(run / "tb"),
                    verbose=verbose, **_sb3_kwargs(cfg, venv.action_space.shape[0]))
        scale_output_layer(model, float(hp.get("init_output_scale", 1.0)))
    write_run_config(run, cfg, {"finished": False, "num_timesteps": int(model.num_timesteps)})
    callback, eval_env = _callbacks(run, cfg, callbacks)
    try:
        remaining = total - int(model.num_timesteps)
        if remaining > 0:
            model.learn(remaining, callback=callback, reset_num_timesteps=ckpt is None, progress_bar=progress,
                        tb_log_name=cfg.algo)
    except KeyboardInterrupt:
        steps = save_checkpoint(run, model)
        write_run_config(run, cfg, {"finished": False, "num_timesteps": steps})
        _close(venv, eval_env)
        raise TrainingInterrupted(f"training interrupted at {steps} of {total} timesteps; checkpoint saved in "
                                  f"{run / 'checkpoints'}; continue with resume=True (armbench train --resume "
                                  f"--out {run})") from None
    _save_atomically(model.save, run / "model.zip")
    _save_pickle_atomically(venv, run / "vecnormalize.pkl")
    if not (run / "best_model.zip").is_file():  # no evaluation ran (a budget below eval_freq)
        _save_atomically(model.save, run / "best_model.zip")
        _save_pickle_atomically(venv, run / "best_vecnormalize.pkl")
    write_run_config(run, cfg, {"finished": True, "num_timesteps": int(model.num_timesteps)})
    _close(venv, eval_env)
    return run


def _close(*envs: Any) -> None:
    for env in envs:
        try:
            env.close()
        except (EOFError, BrokenPipeError, ConnectionError, OSError):  # subprocesses already gone after Ctrl-C
            pass


__all__ = ["TrainingInterrupted", "algo_class", "latest_checkpoint", "make_env", "package_versions",
           "read_run_config", "save_checkpoint", "train", "write_run_config"]
