"""A short demo: both robots track their standard task (:mod:`armbench.core.robots`) under computed-torque
control, on each backend.

The controller's model is always the paper's closed-form model; the plant is either the PyBullet URDF arm (with
the rotor inertia) or the paper model itself (analytic backend). It prints the RMS and maximum tracking error per
joint. The main job is the study (``armbench study``).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from armbench.baselines import make_controller
from armbench.core.robots import robot_spec
from armbench.envs.backends import make_backend
from armbench.envs.dynamics import load_model
from armbench.envs.references import make_reference


@dataclasses.dataclass
class DemoResult:
    robot: str
    backend: str
    rms: np.ndarray  # rad, per joint
    max_abs: np.ndarray  # rad, per joint
    peak_torque: np.ndarray  # N·m, per joint


def run_demo(
    robot: str, backend: str = "pybullet", move_seconds: float = 2.0, hold_seconds: float = 1.0,
    kp: float = 100.0, kv: float = 20.0, dt: float = 1e-3,
) -> DemoResult:
    """Track the robot's standard task with PD computed torque (ωn = √kp, control at every physics step) for
    ``move_seconds + hold_seconds``."""
    nominal = load_model(robot, source="seed")
    spec = robot_spec(robot)
    q0 = np.array(spec.q_home)
    q_final = None if spec.q_final is None else np.array(spec.q_final)
    reference = make_reference(spec.reference, spec.n_dof, q0, q_final, move_seconds)
    plant = make_backend(backend, robot=robot, dt=dt) if backend == "pybullet" else make_backend(
        backend, model=nominal, dt=dt
    )
    plant.reset(q0, np.zeros(6))
    ctc = make_controller("ctc-pd", nominal, kp=kp, kv=kv)
    steps = int(round((move_seconds + hold_seconds) / dt))
    errors, torques = np.empty((steps, 6)), np.empty((steps, 6))
    for k in range(steps):
        t = k * dt
        q, qd = plant.state()
        ref = reference(t)
        tau = ctc.compute(t, q, qd, ref)
        plant.step(tau)
        errors[k], torques[k] = ref[0] - q, tau
    return DemoResult(robot, backend, np.sqrt(np.mean(errors**2, axis=0)), np.abs(errors).max(axis=0),
                      np.abs(torques).max(axis=0))


def main(robots: list[str], backends: list[str]) -> list[DemoResult]:
    results = []
    print("PD computed-torque control (kp = 100 1/s², kv = 20 1/s) on each robot's standard task, 3 s;")
    print("controller model: the paper's closed form. Errors in mrad.\n")
    header = f"{'robot':8} {'plant':9} " + " ".join(f"{'j' + str(i + 1):>7}" for i in range(6)) + "    overall"
    for robot in robots:
        print(header)
        for backend in backends:
            r = run_demo(robot, backend)
            results.append(r)
            overall = float(np.sqrt(np.mean(r.rms**2)))
            print(f"{robot:8} {backend:9} " + " ".join(f"{1e3 * x:7.3f}" for x in r.rms)
                  + f"  RMS {1e3 * overall:.3f}")
            print(f"{'':8} {'':9} " + " ".join(f"{1e3 * x:7.3f}" for x in r.max_abs) + "  max |e|")
        print()
    return results
