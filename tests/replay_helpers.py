"""Helpers shared by the HDL front-end tests (imported as a plain module: pytest puts tests/ on sys.path): a
Python controller in closed loop on a plant, logged as the graph inputs of one control period each."""

from __future__ import annotations

import numpy as np
from armbench.baselines import make_controller
from armbench.hdl.frontends import smc_full


def replay(controller: str, robot: str, scenario: str, seconds: float, gains: tuple = (), model_name: str = "paper"):
    """(input log, the controller's torques clipped at the limits (T, 6), the controller after its replay) of
    registry controller ``controller`` on ``model_name`` controlling ``robot`` in ``scenario``: the run logs the
    graph inputs, then the controller is replayed on the log from a reset, called at t = k·1 ms. The plant is the
    one the controller's model describes (the seed model's analytic plant for "paper", the URDF model's for
    "plant"), so an observer or an adaptive law sees the disturbance, not a model mismatch."""
    from armbench.hdl.sim.plant import JOINT_SIGNALS, run_loop

    model = smc_full.nominal_model(robot, model_name)
    lim = model.limits.torque
    ctrl = make_controller(controller, model, **dict(gains))

    def torque(k: int, x: dict) -> np.ndarray:
        v = {s: np.array([x[f"{s}{i + 1}"] for i in range(6)]) for s in JOINT_SIGNALS}
        return np.clip(ctrl.compute(k * 1e-3, v["q"], v["qd"], (v["q_d"], v["qd_d"], v["qdd_d"])), -lim, lim)

    calls = []

    def step(x: dict) -> dict:
        tau = torque(len(calls), x)
        calls.append(None)
        return {f"tau{i + 1}": tau[i] for i in range(6)}

    ctrl.reset()
    names = [f"{s}{i + 1}" for s in JOINT_SIGNALS for i in range(6)]
    source = "seed" if model_name == "paper" else "urdf"
    _, log = run_loop(step, names, robot=robot, scenario=scenario, seconds=seconds, joints=6, model_source=source)
    log = {k: np.asarray(v) for k, v in log.items()}
    ctrl.reset()
    want = np.array([torque(k, {name: v[k] for name, v in log.items()}) for k in range(len(log["q1"]))])
    return log, want, ctrl
