"""Training of residual (and pure) SB3 agents: :func:`train`, resumable and interrupt-safe.

A run folder holds::

    config.yaml            the TrainConfig, the resolved hyperparameters, seed ranges, package versions, status
    model.zip              the final model                    vecnormalize.pkl       its VecNormalize statistics
    best_model.zip         the selected model (below)         best_vecnormalize.pkl  the statistics at that time
    checkpoints/           the checkpoints (below)
    eval/evaluations.npz   the selection log                  tb/                    TensorBoard logs

Selection (:class:`armbench.agents.evaluation.Selection`): at the start best_model.zip is the untrained model
(with ``init_output_scale`` 0 exactly the base); every ``eval_freq`` steps the deterministic policy and the base
run on AGENT_EVAL_SEEDS (each seed on the scenario the training mixture draws for it) and on nominal; the candidate
replaces the best only if its mean paired score log(RMS_base / RMS_agent) beats the best so far (at first 0, the
base's) and it is not worse than its base on nominal (nor diverges more often). The log holds, per evaluation,
the timesteps, the per-seed scores (``results``), the episode lengths, ``accepted`` and ``nominal_ratio``.

A checkpoint at N timesteps is a unit of files in ``checkpoints/``: ``rl_model_<N>_steps.zip`` (the model),
``rl_model_vecnormalize_<N>_steps.pkl``, ``rl_model_replay_buffer_<N>_steps.pkl`` (SAC, TD3) and copies of the best
model pair (``rl_model_best_<N>_steps.zip``, ``rl_model_best_vecnormalize_<N>_steps.pkl``), each written atomically
and flushed to disk, then its manifest ``rl_model_<N>_steps.manifest.json`` (JSON: format, steps, algorithm, each
file's name, size and SHA-256, the evaluation log up to N), written last and atomically. A checkpoint exists only
through a manifest whose files all match it; anything else in ``checkpoints/`` (a ``.tmp`` file, files without a
manifest) is what an interrupted save left, ignored, and deleted with a one-line warning when training starts or
resumes. The latest checkpoint keeps every file; older ones keep their model and VecNormalize (loadable, no longer
resumable: their manifest is rewritten before the replay buffer and best copies are deleted).

Folders written before manifests (config.yaml without ``checkpoint_format``, no manifest in ``checkpoints/``):
a model zip that opens, with its VecNormalize file, is a checkpoint, resumable if its replay buffer is there too
(SAC, TD3); on the first start or resume these get a manifest (``"adopted": true``) and the rest are deleted as
leftovers. The evaluation log is then cut at the checkpoint and the best model is kept as it is. In a folder
whose config.yaml names ``checkpoint_format``, files without a manifest are always leftovers.

``train(cfg, out, resume=True)`` continues from the latest complete checkpoint to the same total, with the
evaluation log and the best model pair restored to that checkpoint (a finished run does nothing). A folder
that holds only leftovers (no complete checkpoint, no finished model) is started afresh, with or without
``resume``.

Signals: SIGINT (Ctrl-C) and SIGTERM (``kill``, ``timeout``, a cluster scheduler) are handled alike. The first
stops the training at the end of the current step, saves a checkpoint and raises :class:`TrainingInterrupted`
(a ``KeyboardInterrupt``: ``armbench train`` exits 130 for either signal). A second one before that stops at once
(then the checkpoint is saved). While a checkpoint (or the final files) is being written, signals wait for it; two
more abort it, leaving the previous complete checkpoint as the latest. A signal during the final files lets
them finish: the run is then complete and ``train`` returns normally. SIGKILL cannot be caught: a resume
continues from the latest complete checkpoint.
"""

from __future__ import annotations

import dataclasses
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
_MANIFEST_RE = re.compile(rf"^{CHECKPOINT_PREFIX}_(\d+)_steps\.manifest\.json$")
#: the files of a checkpoint by role: (infix before the steps, extension)
_ROLES = {"model": ("", ".zip"), "replay": ("replay_buffer_", ".pkl"), "vecnormalize": ("vecnormalize_", ".pkl"),
          "best_model": ("best_", ".zip"), "best_vecnormalize": ("best_vecnormalize_", ".pkl")}
#: any file name a checkpoint save writes
_PART_RE = re.compile(rf"^{CHECKPOINT_PREFIX}_(?:replay_buffer_|best_vecnormalize_|vecnormalize_|best_)?\d+_steps"
                      r"(?:\.zip|\.pkl|\.manifest\.json)$")
MANIFEST_FORMAT = "armbench-checkpoint/1"
#: the run folder's own files (written atomically through "."-prefixed temporary files)
_RUN_FILES = ("config.yaml", "model.zip", "vecnormalize.pkl", "best_model.zip", "best_vecnormalize.pkl")
EVAL_LOG = Path("eval") / "evaluations.npz"


class TrainingInterrupted(KeyboardInterrupt):
    """Training stopped by SIGINT, SIGTERM or any ``KeyboardInterrupt``, after a checkpoint was saved.

    :attr steps: the timesteps of that checkpoint. :attr signum: the signal, ``None`` for a plain
    ``KeyboardInterrupt``.
    """

    def __init__(self, message: str = "", steps: int | None = None, signum: int | None = None):
        super().__init__(message)
        self.steps, self.signum = steps, signum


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


class ScenarioMixture(gym.Env):
    """One env per part of a training mixture ``"a|b|c"``; each reset runs the part its seed draws
    (:func:`armbench.agents.config.draw_scenario`), so the draw is fixed by the episode's seed.

    :param scenario: the mixture's name. :param envs: part → its :class:`~armbench.agents.ResidualWrapper` env
        (equal spaces).
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, scenario: str, envs: dict[str, gym.Env]):
        self.scenario, self.envs = scenario, dict(envs)
        first = next(iter(self.envs.values()))
        for name, env in self.envs.items():
            if env.observation_space != first.observation_space or env.action_space != first.action_space:
                raise ValueError(f"mixture {scenario!r}: part {name!r} has other spaces than the first")
        self.observation_space, self.action_space = first.observation_space, first.action_space
        self.current, self.current_scenario = first, next(iter(self.envs))
        self.robot = first.unwrapped.robot
        self.observation_terms = first.observation_terms

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        from armbench.agents.config import draw_scenario

        if seed is None:  # no seed: a draw from the mixture's own generator (seeded by the first seeded reset)
            seed = int(self.np_random.integers(TRAIN_SEED_END))
        super().reset(seed=seed)
        self.current_scenario = draw_scenario(self.scenario, seed)
        self.current = self.envs[self.current_scenario]
        obs, info = self.current.reset(seed=seed, options=options)
        return obs, {**info, "scenario": self.current_scenario}

    def step(self, action):
        return self.current.step(action)

    def close(self):
        for env in self.envs.values():
            env.close()


def make_env(cfg: TrainConfig, scenario: str | None = None, backend: str | None = None, robot: str | None = None,
             **env_overrides: Any) -> gym.Env:
    """The plain ``gym.Env`` of a run: the scenario env wrapped by :class:`ResidualWrapper` as in training
    (``scenario`` default: the run's; a mixture gives a :class:`ScenarioMixture`). ``env_overrides``: options of
    the ``TrackingEnv`` (e.g. ``episode_seconds`` for a short test)."""
    from armbench.agents.config import mixture_parts
    from armbench.agents.residual import make_residual_env

    name = scenario or cfg.scenario
    parts = mixture_parts(name)
    options = cfg.wrapper_options
    if options["reward"] == "log-relative":  # the batched env's reward; a single env scores the plain log one
        options["reward"] = "log"
    backend = backend or cfg.backend
    if backend == "batched":  # a batched run's single env: the batch's own plant
        backend, env_overrides = "analytic", {"model_source": "urdf", **env_overrides}
    envs = {p: make_residual_env(robot or cfg.robot, p, cfg.base, backend=backend, **options, **env_overrides)
            for p in parts}
    return envs[parts[0]] if len(parts) == 1 else ScenarioMixture(name, envs)


def batched_vec_env(cfg: TrainConfig, start_episode: int = 0) -> Any:
    """The SB3 VecEnv of a batched run: ``cfg.n_envs`` arms of the native batched env, split evenly among the
    training mixture's parts (one batched env each, side by side: :class:`~armbench.agents.vec_env.MixtureVecEnv`),
    each spread over the episode at reset (:class:`~armbench.agents.vec_env.StaggeredStart`), with SB3's episode
    statistics (``VecMonitor``). Arm i is seeded r + i, r drawn in [0, TRAIN_SEED_END − n_envs] from
    ``SeedSequence([cfg.seed, start_episode])`` (a resumed run: fresh training seeds). A part the vector env
    cannot run raises its ``ValueError``."""
    from armbench.agents.config import mixture_parts
    from armbench.agents.vec_env import MixtureVecEnv, SB3VecEnv, StaggeredStart
    from armbench.agents.vec_residual import make_vec_residual_env
    from stable_baselines3.common.vec_env import VecMonitor

    parts = mixture_parts(cfg.scenario)
    options = dict(cfg.wrapper_options)
    arms = cfg.n_envs // len(parts)
    envs: list[Any] = []
    try:
        for part in parts:
            venv = make_vec_residual_env(cfg.robot, part, arms, base=cfg.base, **options)
            envs.append(StaggeredStart(SB3VecEnv(venv, info_keys=())))
    except BaseException:
        for env in envs:
            env.close()
        raise
    mixture = MixtureVecEnv(envs)
    root = np.random.SeedSequence([cfg.seed, int(start_episode)]).generate_state(1)[0]
    mixture.seed(int(root % (TRAIN_SEED_END - cfg.n_envs + 1)))
    return VecMonitor(mixture)


def _env_factory(cfg_dict: dict[str, Any], rank: int, start_episode: int, seeds: Sequence[int] | None) -> gym.Env:
    from stable_baselines3.common.monitor import Monitor

    cfg = TrainConfig.from_dict(cfg_dict)
    return Monitor(EpisodeSeeds(make_env(cfg), root=cfg.seed, rank=rank, start_episode=start_episode, seeds=seeds))


def check_batched_scenarios(cfg: TrainConfig) -> None:
    """``ValueError`` (the vector env's) if a part of a batched run's scenario cannot run batched (e.g. payload);
    builds one arm of each part and closes it."""
    from armbench.agents.config import mixture_parts
    from armbench.agents.vec_residual import make_vec_residual_env

    for part in mixture_parts(cfg.scenario):
        make_vec_residual_env(cfg.robot, part, 1, base=cfg.base, **{**cfg.wrapper_options, "reward": "log"}).close()


def _vec_env(cfg: TrainConfig, n_envs: int, start_episode: int = 0, seeds: Sequence[int] | None = None):
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    if cfg.backend == "batched" and seeds is None:
        return batched_vec_env(cfg, start_episode)
    fns = [functools.partial(_env_factory, cfg.to_dict(), rank, start_episode, seeds) for rank in range(n_envs)]
    return SubprocVecEnv(fns) if n_envs > 1 else DummyVecEnv(fns)


# -- algorithm --------------------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=1)
def _algorithm_classes() -> dict[str, Any]:
    """SAC and TD3 with the base-first warm-up and the critic burn-in (``warmup``, ``critic_burn_in``), and PPO."""
    from stable_baselines3 import PPO, SAC, TD3

    class BaseFirst:
        #: "policy": the untrained policy (with its noise) acts during learning_starts; "random": SB3's uniform
        warmup: str = "random"
        #: gradient steps that update the critics only
        critic_burn_in: int = 0

        def _sample_action(self, learning_starts: int, action_noise: Any = None, n_envs: int = 1):
            if self.warmup == "policy":
                learning_starts = 0  # SB3 then samples the policy (plus action_noise) from the first step
            return super()._sample_action(learning_starts, action_noise, n_envs)

        def _update_learning_rate(self, optimizers: Any) -> None:
            super()._update_learning_rate(optimizers)
            if self._n_updates < self.critic_burn_in:  # Adam with lr 0 leaves the actor and α unchanged
                frozen = [o for o in (self.actor.optimizer, getattr(self, "ent_coef_optimizer", None)) if o]
                for opt in optimizers if isinstance(optimizers, list) else [optimizers]:
                    if any(opt is f for f in frozen):
                        for group in opt.param_groups:
                            group["lr"] = 0.0

    class ResidualSAC(BaseFirst, SAC):
        """SAC with :class:`BaseFirst`'s warm-up and critic burn-in."""

    class ResidualTD3(BaseFirst, TD3):
        """TD3 with :class:`BaseFirst`'s warm-up and critic burn-in."""

    return {"sac": ResidualSAC, "td3": ResidualTD3, "ppo": PPO}


def algo_class(algo: str):
    """The SB3 class of ``algo`` (SAC and TD3 subclassed for the warm-up and burn-in; their files load as SB3's)."""
    return _algorithm_classes()[algo]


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
    if cfg.algo == "sac" and hp.get("target_log_std") is not None:  # a Gaussian's entropy, tanh's share neglected
        kwargs["target_entropy"] = n_actions * (0.5 * np.log(2 * np.pi * np.e) + float(hp["target_log_std"]))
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


def init_policy(model: Any, hp: dict[str, Any]) -> None:
    """The untrained policy as the profile asks: the actor's output layer's weights × ``init_output_scale`` and its
    bias 0 (scale 0: the deterministic action is exactly 0, the agent exactly its base), the Gaussian's log σ at
    ``init_log_std`` (SAC: the log-std head's weights 0, its bias that value; PPO: its log-std parameter)."""
    import torch

    scale = float(hp.get("init_output_scale", 1.0))
    with torch.no_grad():
        if scale != 1.0:
            layer = actor_output_layer(model)
            layer.weight.mul_(scale)
            layer.bias.zero_()
        log_std = hp.get("init_log_std")
        if log_std is not None:
            policy = model.policy
            if hasattr(policy, "action_net"):  # PPO
                policy.log_std.fill_(float(log_std))
            elif isinstance(getattr(policy.actor, "log_std", None), torch.nn.Linear):  # SAC without gSDE
                policy.actor.log_std.weight.zero_()
                policy.actor.log_std.bias.fill_(float(log_std))
    if hasattr(model, "actor_target"):  # TD3: the target actor starts equal to the actor
        model.actor_target.load_state_dict(model.actor.state_dict())


def configure_algorithm(model: Any, hp: dict[str, Any]) -> None:
    """The warm-up and critic burn-in of ``hp`` on a SAC/TD3 model of :func:`algo_class` (after creating or loading
    it); nothing for PPO."""
    if hasattr(model, "critic_burn_in"):
        model.warmup = str(hp.get("warmup", "random"))
        model.critic_burn_in = int(hp.get("critic_burn_in", 0))


def build_model(cfg: TrainConfig, venv: Any, tensorboard_log: str | None = None, verbose: int = 0) -> Any:
    """A fresh SB3 model of ``cfg`` on ``venv``, initialised (:func:`init_policy`) and configured
    (:func:`configure_algorithm`) as training starts it."""
    hp = cfg.hyperparameters
    model = algo_class(cfg.algo)("MlpPolicy", venv, seed=cfg.seed, device="cpu", tensorboard_log=tensorboard_log,
                                 verbose=verbose, **_sb3_kwargs(cfg, venv.action_space.shape[0]))
    init_policy(model, hp)
    configure_algorithm(model, hp)
    return model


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
                     "residual": cfg.residual_mode,
                     "hyperparameters": cfg.hyperparameters},
        "seeds": {"training_resets": f"[0, {TRAIN_SEED_END}) from SeedSequence([seed, env index, episode])",
                  "periodic_evaluation": list(AGENT_EVAL_SEEDS)},
        "versions": package_versions(),
        "checkpoint_format": MANIFEST_FORMAT,  # its checkpoints have manifests (module docstring)
        "status": status,
    }
    write_text_atomically(run / "config.yaml", "# armbench train run (armbench.agents)\n" +
                          yaml.safe_dump(to_plain(data), sort_keys=False))


def read_run_config(run: Path) -> dict[str, Any]:
    """The parsed ``config.yaml`` of run folder ``run``: a mapping with a ``config`` mapping (``ValueError`` naming
    the file if it is missing, malformed or of another shape)."""
    import yaml
    from armbench.core.errors import yaml_problem

    path = Path(run) / "config.yaml"
    if not path.is_file():
        raise ValueError(f"{path} not found: not an armbench train run folder (expected config.yaml, model.zip, "
                         "vecnormalize.pkl)")
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: malformed YAML ({yaml_problem(exc)})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("config"), dict):
        raise ValueError(f"{path}: expected the mapping armbench train writes (with a 'config' mapping), got "
                         f"{type(doc).__name__}")
    return doc


# -- checkpoints ------------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Checkpoint:
    """One complete checkpoint of a run (module docstring): ``steps``, its files by role (``model``,
    ``vecnormalize``; while it is the latest also ``replay``, ``best_model``, ``best_vecnormalize``), whether training
    can resume from it, the evaluation log up to it, and its manifest (``None``: a folder written before
    manifests)."""

    steps: int
    files: dict[str, Path]
    resumable: bool
    evaluations: dict[str, Any] | None = None
    manifest: Path | None = None
    data: dict[str, Any] = dataclasses.field(default_factory=dict, compare=False, repr=False)

    @property
    def model(self) -> Path:
        """The model file."""
        return self.files["model"]


@dataclasses.dataclass
class _Scan:
    """What ``checkpoints/`` holds: complete checkpoints by steps, files no complete checkpoint owns, legacy or not."""

    checkpoints: list[Checkpoint]
    leftovers: list[Path]
    legacy: bool = False


def _ckpt_paths(run: Path, steps: int) -> dict[str, Path]:
    d = Path(run) / "checkpoints"
    out = {role: d / f"{CHECKPOINT_PREFIX}_{infix}{steps}_steps{ext}" for role, (infix, ext) in _ROLES.items()}
    out["manifest"] = d / f"{CHECKPOINT_PREFIX}_{steps}_steps.manifest.json"
    return out


def _algo_of(run: Path) -> str | None:
    try:
        return str(read_run_config(run)["config"]["algo"])
    except Exception:  # noqa: BLE001  (no or unreadable config: the algorithm is unknown)
        return None


def _written_before_manifests(run: Path) -> bool:
    """Whether ``run``'s config.yaml predates checkpoint manifests (it does not name their format)."""
    try:
        return "checkpoint_format" not in read_run_config(run)
    except Exception:  # noqa: BLE001  (no or unreadable config: not a legacy run)
        return False


def _read_manifest(path: Path) -> Checkpoint:
    """The checkpoint of manifest ``path`` once every file it lists has its size (and, for a resumable checkpoint,
    its SHA-256); ``ValueError`` saying what is wrong otherwise."""
    import json

    from armbench.core.files import file_sha256

    m = _MANIFEST_RE.match(path.name)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ValueError(f"unreadable manifest ({type(exc).__name__})") from None
    if not m or not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT:
        raise ValueError("not a checkpoint manifest")
    steps = int(m.group(1))
    if data.get("num_timesteps") != steps or not isinstance(data.get("files"), dict):
        raise ValueError("inconsistent manifest")
    expected = _ckpt_paths(path.parent.parent, steps)
    resumable = data.get("resumable") is True
    files: dict[str, Path] = {}
    for role, entry in data["files"].items():
        if role not in _ROLES or not isinstance(entry, dict) or entry.get("name") != expected[role].name:
            raise ValueError(f"unexpected file entry {role!r}")
        p = expected[role]
        if not p.is_file() or p.stat().st_size != entry.get("bytes"):
            raise ValueError(f"{p.name} missing or of the wrong size")
        if resumable and file_sha256(p) != entry.get("sha256"):
            raise ValueError(f"{p.name} does not match its SHA-256")
        files[role] = p
    if "model" not in files or "vecnormalize" not in files or (resumable and data.get("replay_buffer")
                                                                and "replay" not in files):
        raise ValueError("a file of the checkpoint is not listed")
    return Checkpoint(steps, files, resumable, data.get("evaluations"), path, data)


def _is_zip(path: Path) -> bool:
    import zipfile

    try:
        with zipfile.ZipFile(path) as z:
            return z.testzip() is None
    except (OSError, zipfile.BadZipFile):
        return False


def _scan(run: Path, algo: str | None = None) -> _Scan:
    """The checkpoints of ``run`` (module docstring: a manifest makes a checkpoint; a folder without any manifest is
    read by the legacy rule)."""
    folder = Path(run) / "checkpoints"
    if not folder.is_dir():
        return _Scan([], [])
    ours = sorted(p for p in folder.iterdir() if p.is_file() and (
        _PART_RE.match(p.name) or (p.name.startswith(f".{CHECKPOINT_PREFIX}_") and p.name.endswith(".tmp"))))
    manifests = [p for p in ours if _MANIFEST_RE.match(p.name)]
    found: list[Checkpoint] = []
    legacy = not manifests and bool(ours) and _written_before_manifests(Path(run))
    if not legacy:
        for p in manifests:
            try:
                found.append(_read_manifest(p))
            except ValueError:
                continue
    else:  # legacy: a model with its VecNormalize file is a checkpoint; with its replay buffer too, resumable
        algo = algo or _algo_of(Path(run))
        off_policy = None if algo is None else algo in ("sac", "td3")
        for p in ours:
            m = _CKPT_RE.match(p.name)
            if not m:
                continue
            paths = _ckpt_paths(Path(run), int(m.group(1)))
            if not paths["vecnormalize"].is_file() or not _is_zip(p):
                continue
            files = {r: paths[r] for r in ("model", "vecnormalize", "replay") if paths[r].is_file()}
            found.append(Checkpoint(int(m.group(1)), files, "replay" in files or off_policy is False))
    found.sort(key=lambda c: c.steps)
    owned = {p for c in found for p in (*c.files.values(), c.manifest) if p is not None}
    return _Scan(found, [p for p in ours if p not in owned], legacy=legacy)


def checkpoints(run: str | Path) -> list[Checkpoint]:
    """The complete checkpoints of run folder ``run``, oldest first (incomplete leftovers are not listed)."""
    return _scan(Path(run)).checkpoints


def checkpoint_of(model_path: str | Path) -> Checkpoint | None:
    """The complete checkpoint whose model file is ``model_path`` (``checkpoints/rl_model_<N>_steps.zip``), or
    ``None`` if it is not part of one (an interrupted save's leftover)."""
    path = Path(model_path).resolve()
    return next((c for c in checkpoints(path.parent.parent) if c.model == path), None)


def latest_checkpoint(run: str | Path) -> tuple[int, Path] | None:
    """(timesteps, model path) of the latest checkpoint of ``run`` that training can resume from, or ``None``."""
    found = [c for c in checkpoints(run) if c.resumable]
    return (found[-1].steps, found[-1].model) if found else None


def _save_atomically(save: Any, path: Path) -> None:
    """``save(file)`` (an SB3 ``save``, which takes an open binary file) into ``path``, whole or not at all, flushed
    to disk before the rename."""
    import os

    from armbench.core.files import write_atomically

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            save(fh)
            fh.flush()
            os.fsync(fh.fileno())

    write_atomically(path, write)


def _save_pickle_atomically(obj: Any, path: Path) -> None:
    """``obj`` pickled into ``path`` (as VecNormalize.save does), whole or not at all."""
    import pickle

    _save_atomically(functools.partial(pickle.dump, obj), path)


def _copy_atomically(src: Path, dst: Path) -> None:
    import shutil

    def copy(fh: Any) -> None:
        with open(src, "rb") as f:
            shutil.copyfileobj(f, fh)

    _save_atomically(copy, dst)


#: the per-evaluation lists of the selection log besides SB3's three (older logs lack them: all accepted)
_LOG_EXTRAS = ("accepted", "nominal_ratio")


def _evaluation_state(run: Path, evaluation: Any = None) -> dict[str, Any] | None:
    """The selection log (and best accepted mean score) so far: from the selection callback, else from the log
    file."""
    from armbench.core.files import to_plain

    extras: dict[str, list[Any]] = {}
    if evaluation is not None:
        ts, res, lens = evaluation.evaluations_timesteps, evaluation.evaluations_results, evaluation.evaluations_length
        extras = {k: list(getattr(evaluation, f"evaluations_{k}", [])) for k in _LOG_EXTRAS}
    else:
        log = Path(run) / EVAL_LOG
        if not log.is_file():
            return None
        try:
            with np.load(log) as data:
                ts, res, lens = data["timesteps"].tolist(), data["results"].tolist(), data["ep_lengths"].tolist()
                extras = {k: data[k].tolist() for k in _LOG_EXTRAS if k in data}
        except Exception:  # noqa: BLE001  (a damaged log: no log)
            return None
    if not len(ts):
        return None
    accepted = [bool(a) for a in extras.get("accepted") or [True] * len(ts)]
    nominal = [float(x) for x in extras.get("nominal_ratio") or [float("nan")] * len(ts)]
    means = np.mean(np.asarray(res, dtype=float), axis=1)
    best = max((float(m) for m, a in zip(means, accepted, strict=True) if a), default=None)
    return to_plain({"timesteps": [int(t) for t in ts], "results": res, "ep_lengths": lens, "accepted": accepted,
                     "nominal_ratio": nominal, "best_mean_reward": best})


def _write_evaluation_log(run: Path, ev: dict[str, Any] | None) -> None:
    """``eval/evaluations.npz`` (atomically) from an evaluation state; none: no log."""
    from armbench.core.files import write_atomically

    log = Path(run) / EVAL_LOG
    if not ev or not ev.get("timesteps"):
        log.unlink(missing_ok=True)
        return
    kinds = {"accepted": bool, "nominal_ratio": float}  # a plain state holds non-finite floats as strings
    extras = {k: np.asarray([kinds[k](x) for x in ev[k]], dtype=kinds[k]) for k in _LOG_EXTRAS if ev.get(k)}

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as fh:  # a file object: np.savez would append ".npz" to a path
            np.savez(fh, timesteps=np.asarray(ev["timesteps"], dtype=np.int64),
                     results=np.asarray(ev["results"], dtype=float), ep_lengths=np.asarray(ev["ep_lengths"]),
                     **extras)

    write_atomically(log, write)


def save_checkpoint(run: str | Path, model: Any, evaluation: Any = None) -> int:
    """Save a checkpoint of ``model`` at ``model.num_timesteps`` into ``run/checkpoints`` and return the steps.

    The model, replay buffer (off-policy), VecNormalize and the current best model pair are written first (each
    atomically, flushed to disk), the manifest last; then the older checkpoints drop their replay buffer and best
    copies (their model and VecNormalize stay loadable). A complete resumable checkpoint already at these steps
    is kept as it is. ``evaluation``: the run's selection callback (its log goes into the manifest).
    """
    from armbench.core.files import file_sha256, fsync_path, write_json_atomically

    run = Path(run)
    steps = int(model.num_timesteps)
    paths = _ckpt_paths(run, steps)
    if paths["manifest"].is_file():
        try:
            if _read_manifest(paths["manifest"]).resumable:
                return steps
        except ValueError:
            pass
    paths["model"].parent.mkdir(parents=True, exist_ok=True)
    written = ["model"]
    _save_atomically(model.save, paths["model"])
    replay = getattr(model, "replay_buffer", None) is not None
    if replay:
        _save_atomically(model.save_replay_buffer, paths["replay"])
        written.append("replay")
    _save_pickle_atomically(model.get_vec_normalize_env(), paths["vecnormalize"])
    written.append("vecnormalize")
    if (run / "best_model.zip").is_file() and (run / "best_vecnormalize.pkl").is_file():
        _copy_atomically(run / "best_model.zip", paths["best_model"])
        _copy_atomically(run / "best_vecnormalize.pkl", paths["best_vecnormalize"])
        written += ["best_model", "best_vecnormalize"]
    fsync_path(paths["model"].parent)
    manifest = {"format": MANIFEST_FORMAT, "num_timesteps": steps, "algo": type(model).__name__.lower(),
                "replay_buffer": replay, "resumable": True,
                "files": {r: {"name": paths[r].name, "bytes": paths[r].stat().st_size, "sha256": file_sha256(paths[r])}
                          for r in written},
                "evaluations": _evaluation_state(run, evaluation)}
    write_json_atomically(paths["manifest"], manifest)
    fsync_path(paths["model"].parent)
    _prune_checkpoints(run, keep=steps)
    return steps


def _prune_checkpoints(run: Path, keep: int) -> None:
    """Keep every checkpoint's model and VecNormalize (small) but the replay buffer (big) and the best-model copies
    of the latest only: an older manifest is rewritten without them (not resumable) before they are deleted."""
    from armbench.core.files import write_json_atomically

    for c in _scan(run).checkpoints:
        drop = [r for r in ("replay", "best_model", "best_vecnormalize") if r in c.files]
        if c.steps == keep or c.manifest is None or not (drop or c.resumable):
            continue
        data = {**c.data, "resumable": False, "files": {r: e for r, e in c.data["files"].items() if r not in drop}}
        write_json_atomically(c.manifest, data)
        for r in drop:
            c.files[r].unlink(missing_ok=True)


def _tidy(run: Path, scan: _Scan, fresh: bool) -> None:
    """Before training: give legacy checkpoints their manifest, delete what interrupted writes left (and, for a
    fresh start, the files of the abandoned run), with one warning line naming them."""
    import sys

    from armbench.core.files import file_sha256, write_json_atomically

    if scan.legacy:
        for c in scan.checkpoints:
            write_json_atomically(_ckpt_paths(run, c.steps)["manifest"], {
                "format": MANIFEST_FORMAT, "num_timesteps": c.steps, "algo": _algo_of(run), "adopted": True,
                "replay_buffer": "replay" in c.files, "resumable": c.resumable,
                "files": {r: {"name": p.name, "bytes": p.stat().st_size, "sha256": file_sha256(p)}
                          for r, p in c.files.items()},
                "evaluations": None})
    removed = list(scan.leftovers)
    for name in _RUN_FILES:
        removed += sorted(run.glob(f".{name}.*.tmp"))
    removed += sorted((run / "eval").glob(".evaluations*")) if (run / "eval").is_dir() else []
    if fresh:
        removed += [p for p in (run / EVAL_LOG, *(run / n for n in _RUN_FILES if n != "config.yaml")) if p.is_file()]
    for p in removed:
        p.unlink(missing_ok=True)
    if removed:
        names = ", ".join(p.name for p in removed[:4]) + (f" and {len(removed) - 4} more" if len(removed) > 4 else "")
        print(f"warning: {run}: removed {len(removed)} file(s) left by an interrupted run ({names})", file=sys.stderr)


def _restore_run_state(run: Path, ckpt: Checkpoint) -> None:
    """The evaluation log and best model pair as they were at ``ckpt`` (what came after it is redone)."""
    if ckpt.manifest is None:  # legacy: keep the log's entries up to the checkpoint and the best model as it is
        log = run / EVAL_LOG
        state = _evaluation_state(run)
        if state is not None:
            keep = [i for i, t in enumerate(state["timesteps"]) if t <= ckpt.steps]
            state = {k: [state[k][i] for i in keep] for k in ("timesteps", "results", "ep_lengths", *_LOG_EXTRAS)}
        elif log.is_file():
            import sys

            print(f"warning: {log}: unreadable, the evaluations before the checkpoint are dropped", file=sys.stderr)
        _write_evaluation_log(run, state)
        return
    _write_evaluation_log(run, ckpt.evaluations)
    for role, name in (("best_model", "best_model.zip"), ("best_vecnormalize", "best_vecnormalize.pkl")):
        if role in ckpt.files:
            _copy_atomically(ckpt.files[role], run / name)
        else:
            (run / name).unlink(missing_ok=True)


def _rollout_steps(model: Any, n_envs: int) -> int | None:
    """The timesteps one SB3 rollout collects (off-policy: train_freq in steps; PPO: n_steps), ``None`` if not
    fixed (train_freq in episodes)."""
    tf = getattr(model, "train_freq", None)
    if tf is not None:
        return int(tf.frequency) * n_envs if getattr(tf.unit, "value", tf.unit) == "step" else None
    n = getattr(model, "n_steps", None)
    return int(n) * n_envs if n else None


def _callbacks(run: Path, cfg: TrainConfig, extra: Sequence[Any], stop: Any = None, stop_at: int | None = None):
    import contextlib

    from armbench.agents.evaluation import Selection
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EveryNTimesteps

    hp = cfg.hyperparameters

    def deferred() -> Any:
        return stop.deferred() if stop is not None else contextlib.nullcontext()

    holder: dict[str, Any] = {}

    class Checkpoint(BaseCallback):
        """A checkpoint every ``every`` steps; stops the training (at a step's end) once a signal asked for it, or
        at ``stop_at`` (a resumed run whose rollouts would run past the total)."""

        def __init__(self, every: int):
            super().__init__()
            self.every, self.next_at = int(every), None

        def _on_step(self) -> bool:
            if self.next_at is None:
                self.next_at = (self.num_timesteps // self.every + 1) * self.every
            if self.num_timesteps >= self.next_at:
                with deferred():
                    save_checkpoint(run, self.model, holder.get("evaluation"))
                self.next_at = (self.num_timesteps // self.every + 1) * self.every
            if stop_at is not None and self.num_timesteps >= stop_at:
                return False
            return not (stop is not None and stop.requested)

    class EveryMultiple(EveryNTimesteps):
        """Trigger at every multiple of n_steps of the run's total timesteps (so a resumed run keeps the grid)."""

        def _init_callback(self) -> None:
            super()._init_callback()
            self.last_time_trigger = (self.model.num_timesteps // self.n_steps) * self.n_steps

    selection = Selection(cfg)
    evaluation = SelectionCallback(run, selection, best_floor=0.0 if cfg.base != "none" else -np.inf,
                                   deferred=deferred)
    holder["evaluation"] = evaluation
    state = _evaluation_state(run)
    if state is not None:  # resume: keep the earlier evaluations and the best so far
        evaluation.evaluations_timesteps = list(state["timesteps"])
        evaluation.evaluations_results = list(state["results"])
        evaluation.evaluations_length = list(state["ep_lengths"])
        evaluation.evaluations_accepted = list(state["accepted"])
        evaluation.evaluations_nominal_ratio = list(state["nominal_ratio"])
        if state["best_mean_reward"] is not None:
            evaluation.best_mean_reward = max(evaluation.best_mean_reward, float(state["best_mean_reward"]))
    periodic = EveryMultiple(int(hp["eval_freq"]), evaluation)
    # the evaluation of a step comes before its checkpoint, so the checkpoint's log holds it
    return CallbackList([periodic, Checkpoint(int(hp["checkpoint_freq"])), *extra]), selection, evaluation


@functools.lru_cache(maxsize=1)
def _selection_callback_class():
    from stable_baselines3.common.callbacks import BaseCallback

    class SelectionCallback(BaseCallback):
        """Each call: score the model's deterministic policy against its base (:class:`Selection`), append it to the
        log (``eval/evaluations.npz``: timesteps, per-seed scores as ``results``, episode lengths, ``accepted``,
        ``nominal_ratio``) and, if accepted and better than the best so far (at first ``best_floor``: 0, the base's
        own score, which the untrained zero policy saved at the start has), save it as best_model.zip with its
        VecNormalize statistics."""

        def __init__(self, run: Path, selection: Any, best_floor: float, deferred: Any):
            super().__init__()
            self.run, self.selection, self.deferred = run, selection, deferred
            self.best_mean_reward = float(best_floor)
            self.evaluations_timesteps: list[int] = []
            self.evaluations_results: list[list[float]] = []
            self.evaluations_length: list[list[int]] = []
            self.evaluations_accepted: list[bool] = []
            self.evaluations_nominal_ratio: list[float] = []

        def _on_step(self) -> bool:
            model = self.model
            norm = model.get_vec_normalize_env()

            def act(obs: np.ndarray) -> np.ndarray:
                x = norm.normalize_obs(obs[None]) if norm is not None else obs[None]
                return model.predict(x, deterministic=True)[0][0]

            result = self.selection.evaluate(act)
            self.evaluations_timesteps.append(int(self.num_timesteps))
            self.evaluations_results.append(result.scores)
            self.evaluations_length.append(result.lengths)
            self.evaluations_accepted.append(result.accepted)
            self.evaluations_nominal_ratio.append(result.nominal_ratio)
            self.logger.record("eval/score", result.score)
            self.logger.record("eval/nominal_ratio", result.nominal_ratio)
            self.logger.record("eval/accepted", float(result.accepted))
            with self.deferred():
                _write_evaluation_log(self.run, _evaluation_state(self.run, self))
                if result.accepted and result.score > self.best_mean_reward:
                    self.best_mean_reward = result.score
                    _save_atomically(model.save, self.run / "best_model.zip")
                    _save_pickle_atomically(norm, self.run / "best_vecnormalize.pkl")
            return True

    return SelectionCallback


def SelectionCallback(*args: Any, **kwargs: Any) -> Any:  # noqa: N802  (a class built on first use: SB3 is heavy)
    """The run's selection callback (see :func:`_selection_callback_class`)."""
    return _selection_callback_class()(*args, **kwargs)


def train(cfg: TrainConfig, out: str | Path, resume: bool = False, progress: bool = True,
          callbacks: Sequence[Any] = (), verbose: int = 0) -> Path:
    """Train ``cfg`` into run folder ``out`` and return its path (see the module docstring for the files).

    :param cfg: the run's configuration.
    :param out: run folder (created); a folder holding another run (a complete checkpoint or a finished model)
        raises ``ValueError`` unless ``resume``; one holding only an interrupted run's leftovers is started afresh.
    :param resume: continue from the latest complete checkpoint to ``cfg.total_timesteps``; a finished run is left
        as is. The saved config must equal ``cfg`` (``ValueError`` naming the differing keys otherwise).
    :param progress: SB3's progress bar.
    :param callbacks: extra SB3 callbacks (appended after the evaluation and checkpoint callbacks).
    :raises TrainingInterrupted: on SIGINT/SIGTERM or ``KeyboardInterrupt``, after saving a checkpoint.
    """
    from armbench.core.files import StopSignals

    if not isinstance(cfg, TrainConfig):
        raise ValueError(f"cfg must be a TrainConfig, got {type(cfg).__name__}")
    run = Path(out)
    with StopSignals(f"armbench train {run}", unit="step") as stop:
        total = cfg.total_timesteps
        scan = _scan(run, cfg.algo)
        finished = False
        if (run / "config.yaml").is_file():
            saved = read_run_config(run)
            status = saved.get("status") or {}
            finished = bool(status.get("finished")) and (run / "model.zip").is_file() \
                and int(status.get("num_timesteps", 0)) >= total
            if not resume and (finished or scan.checkpoints):
                raise ValueError(f"{run} already holds a run (config.yaml); pass resume=True (--resume) to continue "
                                 "it or choose another --out")
            if resume:
                diff = sorted(k for k, v in cfg.to_dict().items() if saved["config"].get(k) != v)
                if diff:
                    raise ValueError(f"resume of {run}: the config differs from the saved one in {diff} (saved: "
                                     f"{ {k: saved['config'].get(k) for k in diff} }, given: "
                                     f"{ {k: cfg.to_dict()[k] for k in diff} })")
                if finished:
                    print(f"{run}: already finished ({status['num_timesteps']} of {total} timesteps); nothing to do")
                    return run
        ckpt = next((c for c in reversed(scan.checkpoints) if c.resumable), None) if resume else None
        if resume and ckpt is None and scan.checkpoints:
            raise ValueError(f"resume of {run}: its checkpoints ({', '.join(c.model.name for c in scan.checkpoints)})"
                             " lack the replay buffer a resume needs; start over in another --out")
        return _train(cfg, run, ckpt, scan, stop, progress, callbacks, verbose)


def _train(cfg: TrainConfig, run: Path, ckpt: Checkpoint | None, scan: _Scan, stop: Any, progress: bool,
           callbacks: Sequence[Any], verbose: int) -> Path:
    """:func:`train` once the folder is checked, under the signal guard ``stop``."""
    import torch
    from stable_baselines3.common.vec_env import VecNormalize

    total, hp, cls = cfg.total_timesteps, cfg.hyperparameters, algo_class(cfg.algo)
    run.mkdir(parents=True, exist_ok=True)
    _tidy(run, scan, fresh=ckpt is None)
    if stop.requested:
        raise TrainingInterrupted(f"training interrupted by {stop.signal_name or 'a signal'} before it began; "
                                  "nothing to save", ckpt.steps if ckpt else 0, stop.signum)
    torch.set_num_threads(int(hp.get("torch_threads", 1)))
    episode_steps = int(round(EPISODE_SECONDS / cfg.control_dt))
    if ckpt is not None:
        start_steps = ckpt.steps
        _restore_run_state(run, ckpt)
        venv = VecNormalize.load(str(ckpt.files["vecnormalize"]),
                                 _vec_env(cfg, cfg.n_envs, start_episode=start_steps // (cfg.n_envs * episode_steps)))
        model = cls.load(ckpt.model, env=venv, device="cpu", tensorboard_log=str(run / "tb"))
        configure_algorithm(model, hp)
        if "replay" in ckpt.files and hasattr(model, "load_replay_buffer"):
            model.load_replay_buffer(ckpt.files["replay"])
        print(f"{run}: resuming from {ckpt.model.name} ({start_steps} of {total} timesteps)")
    else:
        if (run / "config.yaml").is_file():
            print(f"{run}: no checkpoint to resume from; starting")
        # the scaled observation has fixed scales: VecNormalize then only carries the (optional) reward scaling
        venv = VecNormalize(_vec_env(cfg, cfg.n_envs), norm_obs=cfg.observation == "raw",
                            norm_reward=bool(hp.get("norm_reward", False)), gamma=float(hp.get("gamma", 0.99)),
                            clip_obs=10.0)
        if not venv.norm_obs:  # unused statistics (mean 0, variance 1), kept so the file names the observation shape
            from stable_baselines3.common.running_mean_std import RunningMeanStd

            venv.obs_rms = RunningMeanStd(shape=venv.observation_space.shape)
        model = build_model(cfg, venv, tensorboard_log=str(run / "tb"), verbose=verbose)
        # the fallback best: the untrained policy (with init_output_scale 0 exactly the base)
        _save_atomically(model.save, run / "best_model.zip")
        _save_pickle_atomically(venv, run / "best_vecnormalize.pkl")
    write_run_config(run, cfg, {"finished": False, "num_timesteps": int(model.num_timesteps)})
    # SB3 collects whole rollouts: from a step off their grid (an interrupt's checkpoint) it would pass the total
    rollout = _rollout_steps(model, cfg.n_envs)
    aligned = rollout is not None and (total - int(model.num_timesteps)) % rollout == 0
    callback, selection, evaluation = _callbacks(run, cfg, callbacks, stop, stop_at=None if aligned else total)
    interrupted = False
    try:
        remaining = total - int(model.num_timesteps)
        if remaining > 0 and not stop.requested:
            model.learn(remaining, callback=callback, reset_num_timesteps=ckpt is None, progress_bar=progress,
                        tb_log_name=cfg.algo)
    except KeyboardInterrupt:
        interrupted = True
    except (EOFError, BrokenPipeError, ConnectionError):  # the envs' subprocesses ended by the same Ctrl-C
        if not stop.requested:
            raise
        interrupted = True
    steps = int(model.num_timesteps)
    if interrupted or (stop.requested and steps < total):
        how = f" by {stop.signal_name}" if stop.signal_name else ""
        resume = f"continue with resume=True (armbench train --resume --out {run})"
        if steps == 0:
            _close(venv, selection)
            raise TrainingInterrupted(f"training interrupted{how} before its first step; nothing to save", 0,
                                      stop.signum)
        try:
            if stop.aborted:
                raise KeyboardInterrupt
            with stop.deferred():
                steps = save_checkpoint(run, model, evaluation)
                write_run_config(run, cfg, {"finished": False, "num_timesteps": steps})
        except KeyboardInterrupt:
            last = latest_checkpoint(run)
            raise TrainingInterrupted(
                f"training interrupted{how} at {steps} of {total} timesteps, its checkpoint aborted; the last "
                f"complete one is {last[1].name if last else 'none'}; {resume}", steps, stop.signum) from None
        finally:
            _close(venv, selection)
        raise TrainingInterrupted(f"training interrupted{how} at {steps} of {total} timesteps; checkpoint saved in "
                                  f"{run / 'checkpoints'}; {resume}", steps, stop.signum) from None
    try:
        with stop.deferred():  # the final files: a signal now waits for them (the run is then finished)
            save_checkpoint(run, model, evaluation)
            _save_atomically(model.save, run / "model.zip")
            _save_pickle_atomically(venv, run / "vecnormalize.pkl")
            if not (run / "best_model.zip").is_file():  # no evaluation ran (a budget below eval_freq)
                _save_atomically(model.save, run / "best_model.zip")
                _save_pickle_atomically(venv, run / "best_vecnormalize.pkl")
            write_run_config(run, cfg, {"finished": True, "num_timesteps": steps})
    except KeyboardInterrupt:
        raise TrainingInterrupted(f"interrupted while writing the final files at {steps} of {total} timesteps; "
                                  f"resume=True (armbench train --resume --out {run}) writes them", steps,
                                  stop.signum) from None
    finally:
        _close(venv, selection)
    return run


def _close(*envs: Any) -> None:
    for env in envs:
        try:
            env.close()
        except (EOFError, BrokenPipeError, ConnectionError, OSError):  # subprocesses already gone after Ctrl-C
            pass


__all__ = ["Checkpoint", "ScenarioMixture", "TrainingInterrupted", "algo_class", "batched_vec_env", "build_model",
           "check_batched_scenarios", "checkpoint_of", "checkpoints", "configure_algorithm", "init_policy",
           "latest_checkpoint", "make_env", "package_versions", "read_run_config", "save_checkpoint", "train",
           "write_run_config"]
