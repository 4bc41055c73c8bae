"""``TrackingEnv`` trajectories stay bit-identical to a recorded reference.

Each configuration of :data:`CONFIGS` (both robots, both backends, decimation 1 and 5, locked joints, every
disturbance kind, the ``realistic`` scenario, ctc-pd and pid sub-step controllers, a divergence, resets) is run
with seeded random actions; every observation, reward, terminated/truncated flag, info entry, reset info and
the physics observer's stream is compared byte for byte with ``tests/fixtures/env_bits.npz``: SHA-256 digests
for every configuration, and the full arrays of the first :data:`FULL_ARRAYS` configurations (to locate a first
difference).

Re-record (only after a deliberate change of the env's numbers)::

    .venv/bin/python -m tests.test_env_bits --record
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

FIXTURE = Path(__file__).parent / "fixtures" / "env_bits.npz"
#: configurations whose full arrays are stored as well as their digests
FULL_ARRAYS = 2

ALL_KINDS = [
    {"name": "delay", "steps": 2},
    {"name": "saturation", "fraction": 0.6},
    {"name": "constant", "value": [1.0, -2.0, 0.5], "joints": [0, 1, 2]},
    {"name": "seed002-d2"},
    {"name": "step", "value": 2.0, "t_start": 0.05},
    {"name": "impulse", "value": 5.0, "t_start": 0.02, "duration": 0.01},
    {"name": "sinusoid", "amplitude": 2.0, "frequency": 3.0},
    {"name": "band-limited-noise", "std": 2.0, "sample_time": 0.01},
    {"name": "friction", "viscous": 0.3, "coulomb": 0.5},
    {"name": "ee-wrench", "force": [5.0, 0.0, -10.0], "moment": [0.0, 0.5, 0.0]},
    {"name": "sensor-noise", "q_std": 1e-3, "qd_std": 1e-2},
    {"name": "parameter-uncertainty", "mass_scale": {"uniform": [0.9, 1.1]}},
    {"name": "payload", "mass": {"uniform": [0.5, 1.5]}},
]

#: name -> (env options, steps, action scale, substep controller name or None, physics observer)
CONFIGS: dict[str, dict[str, Any]] = {
    "puma-pb-nominal": dict(env=dict(robot="puma560", episode_seconds=0.1), steps=240, scale=0.4),
    "prob-pb-dec5-realistic": dict(env=dict(robot="prob", control_dt=5e-3, episode_seconds=0.2,
                                            scenario="realistic"), steps=90, scale=0.3, observe=True),
    "prob-pb-nominal": dict(env=dict(robot="prob", episode_seconds=0.1), steps=250, scale=0.4),
    "puma-pb-dec5": dict(env=dict(robot="puma560", control_dt=5e-3, episode_seconds=0.25), steps=120, scale=0.3),
    "puma-an-nominal": dict(env=dict(robot="puma560", backend="analytic", episode_seconds=0.1), steps=250,
                            scale=0.4),
    "prob-an-dec5": dict(env=dict(robot="prob", backend="analytic", control_dt=5e-3, episode_seconds=0.25),
                         steps=120, scale=0.3),
    "puma-an-urdf-sie": dict(env=dict(robot="puma560", backend="analytic", model_source="urdf",
                                      integrator="semi-implicit-euler", episode_seconds=0.1), steps=200, scale=0.4),
    "puma-pb-locked": dict(env=dict(robot="puma560", active_joints=(0, 1, 2), episode_seconds=0.1,
                                    observation=("q", "e", "ie", "qd_ref")), steps=250, scale=0.4, observe=True),
    "prob-an-locked-dec5": dict(env=dict(robot="prob", backend="analytic", active_joints=(1, 3, 4),
                                         control_dt=5e-3, episode_seconds=0.2), steps=100, scale=0.3),
    "puma-pb-realistic": dict(env=dict(robot="puma560", episode_seconds=0.15, scenario="realistic"), steps=300,
                              scale=0.3),
    "prob-an-realistic-dec5": dict(env=dict(robot="prob", backend="analytic", control_dt=5e-3, episode_seconds=0.2,
                                            scenario="realistic"), steps=100, scale=0.3),
    "puma-pb-all-kinds": dict(env=dict(robot="puma560", episode_seconds=0.1, disturbance=ALL_KINDS), steps=250,
                              scale=0.3, observe=True),
    "prob-pb-all-kinds-dec5": dict(env=dict(robot="prob", control_dt=5e-3, episode_seconds=0.2,
                                            disturbance=ALL_KINDS), steps=100, scale=0.3),
    "puma-an-all-kinds-locked": dict(env=dict(robot="puma560", backend="analytic", active_joints=(0, 2, 4),
                                              episode_seconds=0.1, disturbance=ALL_KINDS), steps=250, scale=0.3),
    "puma-pb-command": dict(env=dict(robot="puma560", episode_seconds=0.1, disturbance=[
        {"name": "saturation", "fraction": 0.5}, {"name": "delay", "steps": 3}]), steps=200, scale=0.8),
    "prob-pb-torque": dict(env=dict(robot="prob", episode_seconds=0.1, disturbance=[
        {"name": "constant", "value": 2.0}, {"name": "constant", "value": -1.0, "joints": [2]},
        {"name": "ee-wrench", "force": [0.0, 3.0, -5.0], "t_start": 0.03, "duration": 0.04}]), steps=200,
        scale=0.3),
    "puma-pb-sensor": dict(env=dict(robot="puma560", episode_seconds=0.1, disturbance="sensor-noise"), steps=200,
                           scale=0.3),
    "prob-pb-plant-locked": dict(env=dict(robot="prob", episode_seconds=0.1, active_joints=(0, 1, 2, 3),
                                          disturbance=[{"name": "payload", "mass": 2.0},
                                                       {"name": "parameter-uncertainty",
                                                        "mass_scale": {"uniform": [0.8, 1.2]}}]),
                                 steps=200, scale=0.3),
    "puma-pb-ctc-pd": dict(env=dict(robot="puma560", episode_seconds=0.1), steps=250, scale=0.05,
                           controller="ctc-pd", observe=True),
    "prob-pb-ctc-pd-dec5-realistic": dict(env=dict(robot="prob", control_dt=5e-3, episode_seconds=0.2,
                                                   scenario="realistic"), steps=100, scale=0.05,
                                          controller="ctc-pd"),
    "puma-pb-ctc-pd-locked-kinds": dict(env=dict(robot="puma560", active_joints=(1, 2), episode_seconds=0.1,
                                                 disturbance=ALL_KINDS), steps=200, scale=0.05,
                                        controller="ctc-pd"),
    "prob-pb-pid-dec5": dict(env=dict(robot="prob", control_dt=5e-3, episode_seconds=0.25), steps=100,
                             scale=0.05, controller="pid"),
    "puma-an-pid-locked": dict(env=dict(robot="puma560", backend="analytic", active_joints=(0, 1, 2),
                                        episode_seconds=0.1), steps=200, scale=0.05, controller="pid"),
    "prob-an-ctc-pd": dict(env=dict(robot="prob", backend="analytic", episode_seconds=0.1,
                                    disturbance="seed002-d2"), steps=200, scale=0.05, controller="ctc-pd"),
    "puma-pb-diverge": dict(env=dict(robot="puma560", episode_seconds=0.1, divergence_speed_factor=0.1),
                            steps=150, scale=1.3),
    "prob-an-diverge-dec5": dict(env=dict(robot="prob", backend="analytic", control_dt=5e-3,
                                          episode_seconds=0.1, divergence_speed_factor=1.0), steps=60, scale=1.3),
}


class _Observer:
    def __init__(self) -> None:
        self.rows: list[np.ndarray] = []

    def observe(self, t, q, qd, tau_commanded, tau_applied) -> None:
        self.rows.append(np.concatenate([[t], q, qd, tau_commanded, tau_applied]).astype(np.float64))


def _make_env(cfg: dict[str, Any]):
    from armbench.envs.scenarios import scenario_disturbances
    from armbench.envs.tracking_env import TrackingEnv

    opts = dict(cfg["env"])
    scenario = opts.pop("scenario", None)
    if scenario is not None:
        opts["disturbance"] = scenario_disturbances(opts["robot"], scenario)
    return TrackingEnv(**opts)


def _attach(env, name: str) -> None:
    from armbench.baselines import attach_controller
    from armbench.baselines.registry import default_gains, make_controller

    controller = make_controller(name, env.controller_model(), **default_gains(env.robot, name))
    attach_controller(controller, env)


def _info_arrays(info: dict[str, Any]) -> dict[str, np.ndarray]:
    out = {}
    for key, value in info.items():
        if key == "disturbances":
            for name, v in value.items():
                out[f"info.disturbances.{name}"] = np.asarray(v, dtype=np.float64)
        else:
            out[f"info.{key}"] = np.asarray(value, dtype=np.float64)
    return out


def run_config(name: str) -> dict[str, np.ndarray]:
    """Every recorded stream of configuration ``name``, each stacked over its rows (float64)."""
    cfg = CONFIGS[name]
    env = _make_env(cfg)
    if cfg.get("controller"):
        _attach(env, cfg["controller"])
    observer = _Observer() if cfg.get("observe") else None
    if observer is not None:
        env.add_physics_observer(observer)
    rng = np.random.default_rng(12345)
    streams: dict[str, list[np.ndarray]] = {}

    def put(key: str, value: Any) -> None:
        streams.setdefault(key, []).append(np.asarray(value, dtype=np.float64).ravel())

    seed = 7
    obs, info = env.reset(seed=seed)
    resets = [repr(info)]
    put("reset_obs", obs)
    k = env.action_space.shape[0]
    for _ in range(cfg["steps"]):
        action = (rng.uniform(-1.0, 1.0, k) * cfg["scale"]).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        put("obs", obs)
        put("reward", reward)
        put("flags", [terminated, truncated])
        for key, v in _info_arrays(info).items():
            put(key, v)
        put("measured", np.concatenate(env.measured_state))
        if terminated or truncated:
            seed += 1
            obs, info = env.reset(seed=seed if seed % 2 else None)
            resets.append(repr(info))
            put("reset_obs", obs)
    env.close()
    out = {key: np.stack(v) for key, v in streams.items()}
    out["reset_info"] = np.frombuffer("\n".join(resets).encode(), dtype=np.uint8).astype(np.float64)
    if observer is not None:
        out["observer"] = np.stack(observer.rows)
    return out


def digest(a: np.ndarray) -> str:
    """SHA-256 of ``a``'s shape and float64 bytes."""
    a = np.ascontiguousarray(a, dtype=np.float64)
    return hashlib.sha256(repr(a.shape).encode() + a.tobytes()).hexdigest()


def record(path: Path = FIXTURE) -> None:
    """Run every configuration and write the fixture."""
    data: dict[str, np.ndarray] = {}
    for i, name in enumerate(CONFIGS):
        streams = run_config(name)
        keys = sorted(streams)
        data[f"{name}/keys"] = np.array(keys)
        data[f"{name}/digests"] = np.array([digest(streams[k]) for k in keys])
        if i < FULL_ARRAYS:
            for k in keys:
                data[f"{name}/{k}"] = streams[k]
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **data)


@pytest.fixture(scope="module")
def recorded():
    if not FIXTURE.exists():
        pytest.fail(f"missing {FIXTURE.name}; record it with: python -m tests.test_env_bits --record")
    with np.load(FIXTURE) as f:
        return {k: f[k] for k in f.files}


@pytest.mark.parametrize("name", list(CONFIGS))
def test_bit_identical(name: str, recorded) -> None:
    streams = run_config(name)
    keys = [str(k) for k in recorded[f"{name}/keys"]]
    assert sorted(streams) == keys
    for key, want in zip(keys, recorded[f"{name}/digests"], strict=True):
        got = streams[key]
        full = f"{name}/{key}"
        if full in recorded:
            ref = recorded[full]
            assert got.shape == ref.shape, (key, got.shape, ref.shape)
            if got.tobytes() != ref.tobytes():
                rows = np.flatnonzero(np.any(got.view(np.uint64) != ref.view(np.uint64), axis=tuple(
                    range(1, got.ndim))))
                pytest.fail(f"{name}: {key} differs first at row {rows[0]}: {got[rows[0]]} != {ref[rows[0]]}")
        assert digest(got) == str(want), f"{name}: {key} is not bit-identical to the recording"


def test_quintic_hold_is_the_formula_at_s_1() -> None:
    """The quintic's held phase (precomputed) is bit for bit its formula at s = 1 (the fixture's episodes end before
    the PUMA 560's 2 s move does)."""
    from armbench.envs.references import quintic

    q0, q1 = np.array([0.0, -0.3, 0.2, 1.0, -1.0, 0.5]), np.array([0.5, -0.5, 0.5, 0.3, 0.3, -0.3])
    ref, dq = quintic(q0, q1, 2.0), q1 - q0
    for t in (2.0, 2.0 + 1e-12, 3.7, 100.0):
        s = min(max(t / 2.0, 0.0), 1.0)
        pos = 10 * s**3 - 15 * s**4 + 6 * s**5
        want = (q0 + pos * dq, 0.0 * dq, 0.0 * dq)
        got = ref(t)
        assert all(g.tobytes() == w.tobytes() for g, w in zip(got, want, strict=True))
        got[0][:] = 9.0  # fresh arrays: the next call is unchanged
        assert ref(t)[0].tobytes() == want[0].tobytes()


@pytest.mark.parametrize("robot", ["puma560", "prob"])
def test_generated_rotor_model_stays_close(robot: str) -> None:
    """``rotor_model="generated"`` (opt-in) follows the default plant to rounding, not bit for bit."""
    from armbench.envs.backends import make_backend

    runs = []
    for model in ("pybullet", "generated"):
        b = make_backend("pybullet", robot=robot, dt=1e-3, rotor_model=model, joint_damping=0.1,
                         rotor_inertia=[0.3, 0.5, 0.2, 0.05, 0.05, 0.02])
        assert b.correction_source == model
        b.reset(np.full(6, 0.3))
        rng = np.random.default_rng(3)
        qs = []
        for _ in range(500):
            b.apply_external_wrench("ee_link", force=(1.0, 0.0, -2.0))
            qs.append(b.step_state(rng.uniform(-5.0, 5.0, 6))[0])
        runs.append(np.array(qs))
        b.close()
    assert np.max(np.abs(runs[0] - runs[1])) < 1e-8


def test_generated_rotor_model_options() -> None:
    from armbench.envs.backends import make_backend
    from armbench.envs.tracking_env import TrackingEnv

    with pytest.raises(ValueError, match="unknown rotor_model 'fast'"):
        make_backend("pybullet", robot="puma560", rotor_model="fast")
    for options in ({"payload_mass": 1.0}, {"locked_joints": (3, 4, 5)}):
        b = make_backend("pybullet", robot="puma560", rotor_model="generated", **options)
        assert b.correction_source == "pybullet"  # the generated model does not describe this plant
        b.close()
    with pytest.raises(ValueError, match="rotor_model 'generated' is the PyBullet backend's option"):
        TrackingEnv("puma560", backend="analytic", rotor_model="generated")
    with pytest.raises(ValueError, match="unknown rotor_model"):
        TrackingEnv("puma560", rotor_model="numba")
    for robot, used in (("puma560", "generated"), ("prob", "none")):  # the P-Rob's URDF plant has no rotor inertia
        env = TrackingEnv(robot, rotor_model="generated", episode_seconds=0.01)
        env.reset(seed=0)
        assert env._plant.correction_source == used
        env.close()


if __name__ == "__main__":
    if sys.argv[1:] == ["--record"]:
        record()
        print(f"wrote {FIXTURE} ({FIXTURE.stat().st_size} bytes)")
    else:
        sys.exit(pytest.main([__file__, "-q", "-p", "no:randomly"]))
