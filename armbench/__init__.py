"""armbench: robust classical versus learned control of the PUMA 560 and the P-Rob, down to hardware.

Subpackages, each importing only those listed before it (docs/architecture.md):

- ``armbench.core``: shared definitions: the robot registry, the named scenarios, the seed plan, result files,
  metrics and the episode record.
- ``armbench.envs``: robot models (``dynamics``), URDFs (``robots``), simulation backends, disturbances and the
  Gymnasium tracking environments, registered here as ``armbench/Puma560-v0`` and ``armbench/PRob-v0`` (with the
  batched vector env as their ``vector_entry_point``: ``gym.make_vec(id, N, vectorization_mode="vector_entry_point")``).
- ``armbench.baselines``: the seed papers' controllers and gain tuning.
- ``armbench.agents``: residual Stable-Baselines3 agents.
- ``armbench.experiments``: the seed reproductions and the classical-versus-learned study.
- ``armbench.hdl``: fixed-point VHDL export.
"""

from armbench.core.robots import ROBOTS

__version__ = "0.1.0"


def _register_envs() -> None:
    from gymnasium.envs.registration import register, registry

    for robot, spec in ROBOTS.items():
        if spec.env_id not in registry:
            register(id=spec.env_id, entry_point="armbench.envs.tracking_env:TrackingEnv", kwargs={"robot": robot},
                     vector_entry_point="armbench.envs.vector_env:TrackingVectorEnv")


_register_envs()

__all__ = ["__version__"]
