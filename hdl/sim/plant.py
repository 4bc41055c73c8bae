"""The closed loop of a hardware controller with the PUMA (or P-Rob) plant, one sample per control period.

A :class:`PlantLoop` hands out the controller's input samples (by the naming convention of the HDL front ends,
per joint i = 1..n: ``q_d{i}``, ``qd_d{i}``, ``qdd_d{i}`` reference position/speed/acceleration, ``q{i}``, ``qd{i}``
measured position/speed; only the names the graph declares) and takes its outputs ``tau{i}`` (N·m), stepping the
env once per control period. The same loop runs the float controller, the golden model and the GHDL simulation
(from a cocotb coroutine), so their tracking errors compare like for like.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np

JOINT_SIGNALS = ("q_d", "qd_d", "qdd_d", "q", "qd")


class PlantLoop:
    """``robot`` under ``scenario`` for ``seconds``; joints beyond ``joints`` locked. The plant: ``backend``
    "pybullet" (the study's plant) or "analytic" (the RK4-integrated model ``model_source``: "seed", the seed
    paper's closed form, or "urdf", the URDF model of the PyBullet plant; analytic only).

    Use: ``while not loop.done: tau = controller(loop.observe(names)); loop.apply(tau)``; then :meth:`rms_error`.
    """

    def __init__(self, robot: str = "puma560", scenario: str = "nominal", seconds: float = 2.0, joints: int = 6,
                 seed: int = 0, control_dt: float = 1e-3, backend: str = "analytic", model_source: str = "seed"):
        from armbench.envs.scenarios import make_scenario_env

        extra = {"model_source": model_source} if backend == "analytic" else {}
        self.env = make_scenario_env(robot, scenario, backend=backend, episode_seconds=float(seconds),
                                     control_dt=float(control_dt), active_joints=list(range(int(joints))), **extra)
        self.base = self.env.unwrapped
        self.joints = int(joints)
        self.env.reset(seed=int(seed))
        self.done = False
        self.errors: list[np.ndarray] = []  # tracking error of the controlled joints, one per period (rad)

    def observe(self, names: Iterable[str]) -> dict[str, float]:
        """The controller's input samples at the current control instant (only ``names``)."""
        t = self.base.time
        q, qd = self.base.measured_state
        q_d, qd_d, qdd_d = self.base.reference(t)
        signals = {"q_d": q_d, "qd_d": qd_d, "qdd_d": qdd_d, "q": q, "qd": qd}
        out = {}
        for name in names:
            base, joint = _split(name)
            if base not in signals or not 1 <= joint <= self.joints:
                raise ValueError(f"controller input {name!r} is not a plant signal; accepted: "
                                 f"{', '.join(JOINT_SIGNALS)} followed by a joint number 1..{self.joints}")
            out[name] = float(signals[base][joint - 1])
        return out

    def apply(self, outputs: Mapping[str, float]) -> bool:
        """Apply the torques ``tau{i}`` for one control period; returns :attr:`done`."""
        if self.done:
            raise RuntimeError("the episode is over")
        tau = np.array([float(outputs[f"tau{i + 1}"]) for i in range(self.joints)])
        _, _, terminated, truncated, info = self.env.step(tau / self.base.torque_scale)
        self.errors.append(np.asarray(info["tracking_error"][: self.joints], dtype=float))
        self.done = bool(terminated or truncated)
        if info.get("diverged"):
            raise RuntimeError(f"the plant diverged at t = {info['time']:.3f} s")
        return self.done

    def rms_error(self) -> np.ndarray:
        """RMS tracking error per controlled joint over the run, rad."""
        e = np.array(self.errors)
        return np.sqrt(np.mean(e * e, axis=0))

    def close(self) -> None:
        self.env.close()


def _split(name: str) -> tuple[str, int]:
    digits = len(name) - len(name.rstrip("0123456789"))
    if digits == 0:
        return name, 0
    return name[:-digits], int(name[-digits:])


def run_loop(step, input_names: Iterable[str], **loop_kwargs) -> tuple[PlantLoop, dict[str, list[float]]]:
    """Run a synchronous controller ``step(inputs) -> outputs`` in a :class:`PlantLoop`; (loop, input log)."""
    names = list(input_names)
    loop = PlantLoop(**loop_kwargs)
    log: dict[str, list[float]] = {k: [] for k in names}
    try:
        while not loop.done:
            x = loop.observe(names)
            for k, v in x.items():
                log[k].append(v)
            loop.apply(step(x))
    finally:
        loop.close()
    return loop, log


__all__ = ["JOINT_SIGNALS", "PlantLoop", "run_loop"]
