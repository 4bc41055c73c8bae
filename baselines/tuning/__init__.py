"""Gain tuning of the baseline controllers (the fuzzy-hybrid paper's "GDO"): gradient descent through the
differentiable torch rollout, particle swarm optimisation (what that paper's eqs 47–51 describe) and SPSA on the
env's plants.

- :mod:`~armbench.baselines.tuning.tasks`: the named tuning tasks (robot, reference, episode, disturbances);
- :mod:`~armbench.baselines.tuning.settings`: :class:`TuneSettings`, how to tune (method, gains, seeds, plants);
- :mod:`~armbench.baselines.tuning.space`: the tuned gains as a log-factor vector in a box;
- :mod:`~armbench.baselines.tuning.cost`: the cost J (ITAE + RMS error + effort + chattering) and its weights;
- :mod:`~armbench.baselines.tuning.torch_laws`: the controllers' laws in torch (checked against the numpy ones);
- :mod:`~armbench.baselines.tuning.rollout`: the batched torch rollout and the env evaluation;
- :mod:`~armbench.baselines.tuning.optimisers`: PSO and SPSA;
- :mod:`~armbench.baselines.tuning.tuner`: :func:`tune` and its :class:`TuneResult`;
- :mod:`~armbench.baselines.tuning.outputs`: the YAML document and the files of a run;
- :mod:`~armbench.baselines.tuning.commands`: the ``armbench tune`` command.

    from armbench.baselines.tuning import TuneSettings, tune, write_outputs
    result = tune("ctc-pd", "puma-step-noise-limit40", TuneSettings(method="gd"))
    print("\\n".join(result.summary_lines())); write_outputs(result, "runs/tune-ctc-pd")

The names below load their module on first use, so that the command line (which imports
:mod:`~armbench.baselines.tuning.commands`) does not import torch.
"""

from __future__ import annotations

import importlib
from typing import Any

#: exported name -> the submodule that defines it
_EXPORTS = {
    "DIVERGED_PENALTY": "cost", "CostWeights": "cost", "episode_cost": "cost", "episode_terms": "cost",
    "OptimResult": "optimisers", "constriction": "optimisers", "pso": "optimisers", "spsa": "optimisers",
    "EnvEvaluation": "rollout", "TorchRollout": "rollout", "env_costs": "rollout", "make_env": "rollout",
    "TUNING_TASKS": "tasks", "TuningTask": "tasks", "get_task": "tasks",
    "TORCH_LAWS": "torch_laws", "TorchLaw": "torch_laws", "make_torch_law": "torch_laws",
    "DEFAULT_TUNED": "space", "GainSpace": "space", "build_space": "space",
    "METHODS": "settings", "TuneSettings": "settings",
    "TuneResult": "tuner", "tune": "tuner",
    "result_document": "outputs", "write_outputs": "outputs",
    "run_tune_command": "commands",
}


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))


__all__ = sorted(_EXPORTS)
