"""The robot registry: every robot armbench knows, its Gymnasium id, its standard task and its rated payload.

| name | env id | standard task | rated payload |
|---|---|---|---|
| ``puma560`` | ``armbench/Puma560-v0`` | from rest at 0, 2 s quintic to (0.5, −0.5, 0.5, 0.3, 0.3, 0.3) | 2.5 kg |
| ``prob`` | ``armbench/PRob-v0`` | every joint from rest at 0.5 rad, track θd = sin(πt) (the P-Rob paper) | 3 kg |

(Rated payloads: Unimation's rating of the PUMA 560; the P-Rob paper, Section V.)

The standard task is the env's default reference, the study's and the tuner's task, and the demo's move. Joint
limits belong to each robot's model (:func:`armbench.envs.dynamics.load_model`).
"""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class RobotSpec:
    """One robot of the registry.

    :param name: registry key (``"puma560"``, ``"prob"``).
    :param env_id: its Gymnasium id.
    :param q_home: start position of the standard task, at rest, rad (n,).
    :param reference: the standard task's reference kind (``"quintic"``, ``"sine"``; see
        :func:`armbench.envs.references.make_reference`).
    :param q_final: final position of a point-to-point reference, rad (``None`` for ``"sine"``).
    :param move_seconds: duration of a point-to-point move, s.
    :param rated_payload: the payload the arm is rated for, kg.
    """

    name: str
    env_id: str
    q_home: tuple[float, ...]
    reference: str
    q_final: tuple[float, ...] | None
    move_seconds: float
    rated_payload: float

    @property
    def n_dof(self) -> int:
        """Number of joints."""
        return len(self.q_home)


#: every robot, by name (iteration order: the PUMA first)
ROBOTS: dict[str, RobotSpec] = {r.name: r for r in (
    RobotSpec("puma560", "armbench/Puma560-v0", q_home=(0.0,) * 6, reference="quintic",
              q_final=(0.5, -0.5, 0.5, 0.3, 0.3, 0.3), move_seconds=2.0, rated_payload=2.5),
    RobotSpec("prob", "armbench/PRob-v0", q_home=(0.5,) * 6, reference="sine", q_final=None, move_seconds=2.0,
              rated_payload=3.0),
)}


def robot_spec(robot: str) -> RobotSpec:
    """The registry entry of ``robot``; ``ValueError`` listing the names if unknown."""
    if not isinstance(robot, str) or robot not in ROBOTS:
        raise ValueError(f"unknown robot {robot!r}; accepted: {list(ROBOTS)}")
    return ROBOTS[robot]


def check_robot(robot: str) -> str:
    """``robot`` if it is a registered name (``ValueError`` listing the names otherwise)."""
    return robot_spec(robot).name


def robot_of_env_id(env_id: str) -> str:
    """The robot name of a Gymnasium id (``ValueError`` listing the ids if unknown)."""
    for spec in ROBOTS.values():
        if spec.env_id == env_id:
            return spec.name
    raise ValueError(f"unknown env id {env_id!r}; accepted: {[s.env_id for s in ROBOTS.values()]}")


__all__ = ["ROBOTS", "RobotSpec", "check_robot", "robot_of_env_id", "robot_spec"]
