"""Front end "policy": an SB3 MLP policy (SAC, TD3, PPO) as a plain layer list (:class:`MlpSpec`) and as a Dag.

Entry points (for ``armbench export-hdl --controller policy:PATH``)::

    armbench.hdl.frontends.policy.load_policy(path) -> MlpSpec     # a run folder or a model .zip
    MlpSpec.forward(obs) -> actions                                # float64; == model.predict(deterministic=True)
    armbench.hdl.frontends.policy.mlp_dag(spec) -> Dag             # small nets only (scalar graph)

An armbench training run folder (the layout of :mod:`armbench.agents.loading`) holds ``model.zip`` (SB3 SAC, TD3
or PPO), ``vecnormalize.pkl`` (SB3 VecNormalize statistics) and ``config.yaml``; ``best_model.zip`` and
checkpoints pair with their own statistics files (:func:`_normalisation_file`).

The deterministic action of each algorithm, read from SB3's source:

- SAC: ``latent_pi`` MLP → ``mu`` (Linear) → tanh (the squashed Gaussian's mode) → ``unscale_action``;
- TD3: ``actor.mu`` = MLP ending in Linear → Tanh → ``unscale_action``;
- PPO (and A2C): ``mlp_extractor.policy_net`` MLP → ``action_net`` (Linear; the Gaussian's mean) → clipped to the
  action box (``predict`` clips when the policy does not squash).

``unscale_action`` maps [−1, 1] to [low, high]: ``low + (a + 1)·(high − low)/2``. The observation is first
normalised as VecNormalize does, ``clip((obs − mean)/sqrt(var + eps), −clip_obs, clip_obs)``, when the run was
trained with it: the model's statistics file is used when present; when it is missing and the config says the
run was normalised (an armbench run, whose config has ``algo`` and ``robot``, always is; otherwise any of the keys
``normalize``, ``norm_obs``, ``vecnormalize``, ``normalize_obs`` true, at the top level or under
``train``/``agent``), :func:`load_policy` raises.

An armbench residual agent (:class:`armbench.agents.residual.ResidualWrapper`) adds its action to a base
controller's torque; this front end exports the policy network alone (its action in the action box), not the sum.
Its input is the wrapper's observation (``ResidualWrapper.observation_terms`` in order). A run with
``observation: scaled`` (the default of armbench runs) saves VecNormalize statistics that do not normalise
(``norm_obs`` false): the spec then has no normalisation, and the fixed scaling happens in the wrapper, before the
network (:data:`armbench.agents.residual.OBSERVATION_SCALES`: x / scale, or asinh(x / scale) for e, ė, ∫e and S);
hardware in front of the exported net computes it. A run with ``observation: raw`` is normalised here as above.

Supported: flat Box observations (FlattenExtractor), Box actions, Linear layers with ReLU, Tanh or no activation
between them; no gSDE. Anything else → ``ValueError`` naming it.
"""

from __future__ import annotations

import dataclasses
import json
import pickle
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from armbench.hdl.dag import Dag

ACTIVATIONS = ("relu", "tanh", "identity")
ALGORITHMS = ("SAC", "TD3", "PPO", "A2C")
_NORMALISE_KEYS = ("normalize", "norm_obs", "vecnormalize", "normalize_obs")


@dataclasses.dataclass
class Layer:
    """y = act(W x + b): ``weight`` (n_out, n_in), ``bias`` (n_out,), ``activation`` in :data:`ACTIVATIONS`."""

    weight: np.ndarray
    bias: np.ndarray
    activation: str

    @property
    def n_in(self) -> int:
        return int(self.weight.shape[1])

    @property
    def n_out(self) -> int:
        return int(self.weight.shape[0])


@dataclasses.dataclass
class MlpSpec:
    """A float MLP policy: observation normalisation, dense layers, output mapping to the action box.

    The last layer's ``activation`` is ``"identity"``; ``output`` says what follows it: ``"squash"`` (tanh then
    ``low + (a + 1)(high − low)/2``) or ``"clip"`` (clip to [low, high]).
    """

    layers: list[Layer]
    obs_mean: np.ndarray | None  # None: no normalisation
    obs_std: np.ndarray | None  # sqrt(var + eps)
    clip_obs: float | None
    output: str
    action_low: np.ndarray
    action_high: np.ndarray
    algorithm: str = ""
    source: str = ""

    @property
    def n_obs(self) -> int:
        return self.layers[0].n_in

    @property
    def n_act(self) -> int:
        return self.layers[-1].n_out

    def normalise(self, obs: np.ndarray) -> np.ndarray:
        """The network's input for raw observations ``obs`` (..., n_obs)."""
        x = np.asarray(obs, dtype=np.float64)
        if self.obs_mean is None:
            return x
        return np.clip((x - self.obs_mean) / self.obs_std, -self.clip_obs, self.clip_obs)

    def forward(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic actions (..., n_act) in the action box for raw observations (..., n_obs), float64."""
        x = self.normalise(obs)
        for layer in self.layers:
            x = x @ layer.weight.T + layer.bias
            x = _activate(layer.activation, x)
        if self.output == "squash":
            return self.action_low + (np.tanh(x) + 1.0) * 0.5 * (self.action_high - self.action_low)
        return np.clip(x, self.action_low, self.action_high)


def _activate(name: str, x: np.ndarray) -> np.ndarray:
    if name == "relu":
        return np.maximum(x, 0.0)
    if name == "tanh":
        return np.tanh(x)
    return x


# -- loading ---------------------------------------------------------------------------------------------------
def _algorithm_of(zip_path: Path, config: dict) -> str:
    for key in ("algo", "algorithm"):
        for table in (config, config.get("agent") or {}, config.get("train") or {}):
            if isinstance(table, dict) and isinstance(table.get(key), str):
                name = table[key].upper()
                if name not in ALGORITHMS:
                    raise ValueError(f"{zip_path}: algorithm {table[key]!r} is not supported; accepted: "
                                     f"{list(ALGORITHMS)}")
                return name
    try:
        data = json.loads(zipfile.ZipFile(zip_path).read("data"))
        module = data["policy_class"]["__module__"]
    except (KeyError, ValueError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{zip_path} is not a stable-baselines3 model file ({exc})") from None
    for algo in ("sac", "td3"):
        if module == f"stable_baselines3.{algo}.policies":
            return algo.upper()
    if module == "stable_baselines3.common.policies":
        return "PPO"
    raise ValueError(f"{zip_path}: policy class from {module!r} is not supported; accepted: SAC, TD3, PPO, A2C")


def _wants_normalisation(config: dict) -> bool:
    for table in (config, config.get("train"), config.get("agent")):
        if not isinstance(table, dict):
            continue
        for key in _NORMALISE_KEYS:
            value = table.get(key)
            if isinstance(value, dict):
                value = value.get("norm_obs", value.get("enabled", True))
            if value:
                return True
    return False


def _normalisation_file(zip_path: Path) -> tuple[Path, Path]:
    """(run folder, VecNormalize file) of a model file, with :mod:`armbench.agents.loading`'s pairing:
    ``model.zip`` ↔ ``vecnormalize.pkl``, ``best_model.zip`` ↔ ``best_vecnormalize.pkl``,
    ``checkpoints/rl_model_<N>_steps.zip`` ↔ ``checkpoints/rl_model_vecnormalize_<N>_steps.pkl``; any other
    ``X.zip`` ↔ ``vecnormalize.pkl`` beside it."""
    import re

    if zip_path.name == "best_model.zip":
        return zip_path.parent, zip_path.with_name("best_vecnormalize.pkl")
    m = re.fullmatch(r"rl_model_(\d+)_steps\.zip", zip_path.name)
    if m and zip_path.parent.name == "checkpoints":
        return zip_path.parent.parent, zip_path.with_name(f"rl_model_vecnormalize_{m.group(1)}_steps.pkl")
    return zip_path.parent, zip_path.with_name("vecnormalize.pkl")


def _is_armbench_run(config: dict) -> bool:
    """An armbench training run (its config.yaml has ``algo`` and ``robot``): always trained normalised."""
    return isinstance(config.get("algo"), str) and "robot" in config


def _mlp_layers(modules, where: str) -> list[Layer]:
    """Linear/activation modules of an SB3 MLP (nn.Sequential contents) → layers."""
    from torch import nn

    layers: list[Layer] = []
    for m in modules:
        if isinstance(m, nn.Linear):
            w = m.weight.detach().cpu().double().numpy()
            b = m.bias.detach().cpu().double().numpy() if m.bias is not None else np.zeros(w.shape[0])
            layers.append(Layer(w, b, "identity"))
        elif isinstance(m, (nn.ReLU, nn.Tanh)):
            if not layers or layers[-1].activation != "identity":
                raise ValueError(f"{where}: activation {type(m).__name__} does not follow a Linear layer")
            layers[-1].activation = "relu" if isinstance(m, nn.ReLU) else "tanh"
        elif isinstance(m, nn.Identity):
            continue
        else:
            raise ValueError(f"{where}: unsupported module {type(m).__name__}; accepted: Linear, ReLU, Tanh")
    return layers


def load_policy(path: str | Path) -> MlpSpec:
    """The deterministic policy of an SB3 run folder (``model.zip`` [+ ``vecnormalize.pkl``, ``config.yaml``])
    or of a model ``.zip`` (its ``vecnormalize.pkl`` is looked for beside it).

    :raises ValueError: missing files, an unsupported algorithm, architecture or activation (named).
    """
    import stable_baselines3 as sb3
    import yaml
    from gymnasium import spaces
    from stable_baselines3.common.torch_layers import FlattenExtractor

    path = Path(path)
    zip_path = path / "model.zip" if path.is_dir() else path
    if not zip_path.is_file():
        raise ValueError(f"no policy model at {zip_path} (expected a run folder with model.zip, or a .zip file)")
    folder, vn_path = _normalisation_file(zip_path)
    config: dict[str, Any] = {}
    if (folder / "config.yaml").is_file():
        config = yaml.safe_load((folder / "config.yaml").read_text(encoding="utf-8")) or {}
        if not isinstance(config, dict):
            raise ValueError(f"{folder / 'config.yaml'}: expected a mapping")
    algo = _algorithm_of(zip_path, config)
    model = getattr(sb3, algo).load(zip_path, device="cpu")
    policy = model.policy
    if not isinstance(policy.action_space, spaces.Box):
        raise ValueError(f"{zip_path}: action space {policy.action_space} is not a Box; only continuous actions")
    if not isinstance(policy.observation_space, spaces.Box) or len(policy.observation_space.shape) != 1:
        raise ValueError(f"{zip_path}: observation space {policy.observation_space} is not a flat Box")
    if getattr(policy, "use_sde", False):
        raise ValueError(f"{zip_path}: gSDE policies are not supported (use_sde=True)")
    where = f"{zip_path} ({algo})"
    if algo == "SAC":
        actor = policy.actor
        extractor = actor.features_extractor
        layers = _mlp_layers(actor.latent_pi, where) + _mlp_layers([actor.mu], where)
        output = "squash"
    elif algo == "TD3":
        actor = policy.actor
        extractor = actor.features_extractor
        mods = list(actor.mu)
        from torch import nn

        if not mods or not isinstance(mods[-1], nn.Tanh):
            raise ValueError(f"{where}: the actor does not end in Tanh")
        layers = _mlp_layers(mods[:-1], where)
        output = "squash"
    else:
        if policy.squash_output:
            raise ValueError(f"{where}: squashed (gSDE) actor-critic policies are not supported")
        extractor = policy.pi_features_extractor
        layers = _mlp_layers(policy.mlp_extractor.policy_net, where) + _mlp_layers([policy.action_net], where)
        output = "clip"
    if not isinstance(extractor, FlattenExtractor):
        raise ValueError(f"{where}: features extractor {type(extractor).__name__} is not supported; accepted: "
                         "FlattenExtractor (the MlpPolicy default)")
    if layers[-1].activation != "identity":
        raise ValueError(f"{where}: the last Linear layer has an activation ({layers[-1].activation})")
    mean = std = clip = None
    if vn_path.is_file():
        with vn_path.open("rb") as f:
            vn = pickle.load(f)  # noqa: S301 - the user's own training artefact
        if getattr(vn, "norm_obs", False):
            rms = vn.obs_rms
            if isinstance(rms, dict):
                raise ValueError(f"{vn_path}: dict observations are not supported")
            mean = np.asarray(rms.mean, dtype=np.float64)
            std = np.sqrt(np.asarray(rms.var, dtype=np.float64) + float(vn.epsilon))
            clip = float(vn.clip_obs)
            if mean.shape != (layers[0].n_in,):
                raise ValueError(f"{vn_path}: statistics of shape {mean.shape} do not match the policy's "
                                 f"{layers[0].n_in} inputs")
    elif _wants_normalisation(config) or _is_armbench_run(config):
        raise ValueError(f"{folder / 'config.yaml'} says the observations were normalised but {vn_path} is missing")
    space = policy.action_space
    return MlpSpec(layers=layers, obs_mean=mean, obs_std=std, clip_obs=clip, output=output,
                   action_low=np.asarray(space.low, dtype=np.float64),
                   action_high=np.asarray(space.high, dtype=np.float64), algorithm=algo, source=str(zip_path))


def mlp_dag(spec: MlpSpec, max_products: int = 5000) -> Dag:
    """The policy as a scalar :class:`Dag` (inputs ``obs{i}``, outputs ``act{j}``; tanh squash as a ``tanh`` node
    then the affine unscale). Meant for small nets only: more than ``max_products`` weight products → ValueError
    (use :mod:`armbench.hdl.mlp`, the layer-structured path, instead)."""
    products = sum(layer.n_in * layer.n_out for layer in spec.layers)
    if products > max_products:
        raise ValueError(f"the policy has {products} weight products (> max_products={max_products}); a scalar "
                         "Dag of it is too big: use armbench.hdl.mlp (quantise_mlp / emit_mlp_vhdl)")
    dag = Dag("policy")
    x = [dag.input(f"obs{i}") for i in range(spec.n_obs)]
    if spec.obs_mean is not None:
        x = [dag.clamp(dag.mul(dag.sub(xi, dag.const(m)), dag.const(1.0 / s)), -spec.clip_obs, spec.clip_obs)
             for xi, m, s in zip(x, spec.obs_mean, spec.obs_std, strict=True)]
    for layer in spec.layers:
        y = []
        for j in range(layer.n_out):
            acc = dag.const(float(layer.bias[j]))
            for k in range(layer.n_in):
                if layer.weight[j, k] != 0.0:
                    acc = dag.add(acc, dag.mul(x[k], dag.const(float(layer.weight[j, k]))))
            if layer.activation == "relu":
                acc = dag.relu(acc)
            elif layer.activation == "tanh":
                acc = dag.tanh(acc)
            y.append(acc)
        x = y
    for j, v in enumerate(x):
        lo, hi = float(spec.action_low[j]), float(spec.action_high[j])
        if spec.output == "squash":
            v = dag.add(dag.mul(dag.add(dag.tanh(v), dag.const(1.0)), dag.const(0.5 * (hi - lo))), dag.const(lo))
        else:
            v = dag.clamp(v, lo, hi)
        dag.output(f"act{j}", v)
    return dag


__all__ = ["ACTIVATIONS", "ALGORITHMS", "Layer", "MlpSpec", "load_policy", "mlp_dag"]
