"""The generated URDF model against PyBullet (through UrdfRobotModel), its own invariants, its three evaluation
paths (one state on plain floats, numpy batches, torch) and the checked-in generated code.

PyBullet reference: UrdfRobotModel (``calculateMassMatrix`` + diag(rotor), ``calculateInverseDynamics`` +
rotor·q̈, mass scales applied by ``changeDynamics``). The generated code takes each link's inertia tensor as the
PyBullet plant holds it (urdf_symbolic's docstring: PyBullet's diagonalisation of the URDF tensor leaves up to
3e-8 of link 4's inertia out on the PUMA 560); everything else comes from the URDF. The tolerance, 1e-9 relative to
the norm of the reference, is the brief's; the agreement found is ~1e-15.
"""

from __future__ import annotations

import ast
import re

import numpy as np
import pytest
import torch
from armbench.envs.backends import AnalyticBackend, TorchBatchedBackend
from armbench.envs.dynamics.urdf_generated import GeneratedUrdfModel, generated_urdf_module, load_generated_urdf_model
from armbench.envs.dynamics.urdf_model import (
    UrdfRobotModel,
    nominal_parameters,
    resolve_robot,
    robot_gravity,
    rotor_inertia_from_meta,
)
from armbench.envs.dynamics.urdf_symbolic import CONSTANTS_UNPACK, function_sources, serial_chain, urdf_fingerprint

ROBOTS = ["puma560", "prob"]
N_STATES = 200
REL_TOL = 1e-9


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    return request.param


@pytest.fixture(scope="module")
def reference(robot):
    ref = UrdfRobotModel(robot)
    yield ref
    ref.close()


@pytest.fixture(scope="module")
def model(robot):
    return load_generated_urdf_model(robot)


def _perturbed(params, rng):
    """Mass scales in [0.6, 1.6] and rotor inertias scaled by [0.5, 2] (P-Rob: 0.01 i kg·m², its own are 0)."""
    values = {f"mass_scale_{i}": rng.uniform(0.6, 1.6) for i in range(1, 7)}
    values |= {f"rotor_{i}": (params[f"rotor_{i}"] or 0.01 * i) * rng.uniform(0.5, 2.0) for i in range(1, 7)}
    return params.replace(**values)


def _states(model, rng, n):
    q = model.limits.sample_positions(rng, n)
    qd = rng.uniform(-1.0, 1.0, (n, model.n_dof)) * model.limits.velocity
    qdd = rng.uniform(-10.0, 10.0, (n, model.n_dof))
    return q, qd, qdd


def _rel(a, b) -> float:
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(b))


# -- against PyBullet ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("perturbed", [False, True], ids=["nominal", "mass-scaled"])
def test_mass_matrix_and_inverse_dynamics_match_pybullet(robot, reference, model, perturbed):
    rng = np.random.default_rng(100 + perturbed)
    ref, gen = reference, model
    if perturbed:
        params = _perturbed(reference.params, rng)
        ref, gen = reference.with_params(params), model.with_params(params)
    q, qd, qdd = _states(gen, rng, N_STATES)
    err_m, err_id = [], []
    for i in range(N_STATES):
        err_m.append(_rel(gen.mass_matrix(q[i]), ref.mass_matrix(q[i])))
        err_id.append(_rel(gen.inverse_dynamics(q[i], qd[i], qdd[i]), ref.inverse_dynamics(q[i], qd[i], qdd[i])))
    if perturbed:
        ref.close()
    print(f"{robot} {'mass-scaled' if perturbed else 'nominal'}: max rel. error M {max(err_m):.1e}, "
          f"inverse dynamics {max(err_id):.1e}")
    assert max(err_m) < REL_TOL
    assert max(err_id) < REL_TOL


def test_gravity_bias_potential_and_forward_dynamics_match_pybullet(reference, model):
    rng = np.random.default_rng(7)
    q, qd, tau = _states(model, rng, 40)
    for i in range(len(q)):
        assert _rel(model.gravity(q[i]), reference.gravity(q[i])) < REL_TOL
        assert _rel(model.bias(q[i], qd[i]), reference.bias(q[i], qd[i])) < REL_TOL
        assert _rel(model.forward_dynamics(q[i], qd[i], tau[i]), reference.forward_dynamics(q[i], qd[i], tau[i])) < 1e-8
        assert abs(model.potential_energy(q[i]) - reference.potential_energy(q[i])) < 1e-9 * (
            1 + abs(reference.potential_energy(q[i])))


def test_parameters_limits_and_gravity_are_the_urdf_models(robot, reference, model):
    nominal = nominal_parameters(robot)
    assert model.params.names == reference.params.names == nominal.names
    for name in nominal.names:
        assert model.params.spec(name) == nominal.spec(name)
    for field in ("position_low", "position_high", "velocity", "torque"):
        np.testing.assert_array_equal(getattr(model.limits, field), getattr(reference.limits, field))
    assert model.g == reference.g
    assert model.urdf_path == reference.urdf_path
    np.testing.assert_array_equal(model.rotor, reference.rotor)
    with pytest.raises(ValueError, match="must be positive"):
        GeneratedUrdfModel(robot, nominal.replace(mass_scale_3=0.0))
    with pytest.raises(ValueError, match="non-negative"):
        GeneratedUrdfModel(robot, nominal.replace(rotor_2=-1.0))
    with pytest.raises(ValueError, match="parameters must be"):
        GeneratedUrdfModel(robot, model.params.__class__([]))


# -- invariants ---------------------------------------------------------------------------------------------------
def test_mdot_minus_2c_is_skew_symmetric_and_c_matches_the_bias(model):
    rng = np.random.default_rng(3)
    q, qd, _ = _states(model, rng, 50)
    h = 1e-6
    for i in range(len(q)):
        mdot = (model.mass_matrix(q[i] + h * qd[i]) - model.mass_matrix(q[i] - h * qd[i])) / (2 * h)
        c = model.coriolis(q[i], qd[i])
        n = mdot - 2 * c
        assert np.abs(n + n.T).max() < 1e-6 * max(1.0, np.abs(mdot).max())
        np.testing.assert_allclose(c @ qd[i] + model.gravity(q[i]), model.bias(q[i], qd[i]), rtol=0,
                                   atol=1e-12 * np.abs(model.bias(q[i], qd[i])).max())


def test_gravity_is_the_gradient_of_the_potential(model):
    rng = np.random.default_rng(4)
    h = 1e-6
    for q in model.limits.sample_positions(rng, 20):
        grad = [(model.potential_energy(q + h * e) - model.potential_energy(q - h * e)) / (2 * h)
                for e in np.eye(model.n_dof)]
        np.testing.assert_allclose(grad, model.gravity(q), rtol=0, atol=1e-7 * np.abs(model.gravity(q)).max())


def test_mass_scale_is_linear_and_rotor_adds_to_the_diagonal(model):
    rng = np.random.default_rng(5)
    q, qd, _ = _states(model, rng, 5)
    base = model.params
    zero_rotor = model.with_params(base.replace(**{f"rotor_{i}": 0.0 for i in range(1, 7)}))
    doubled = model.with_params(base.replace(mass_scale_4=2.0))
    single = model.with_params(base.replace(mass_scale_4=3.0))
    for i in range(len(q)):
        np.testing.assert_allclose(model.mass_matrix(q[i]) - zero_rotor.mass_matrix(q[i]), np.diag(model.rotor),
                                   atol=1e-12)
        np.testing.assert_allclose(model.coriolis(q[i], qd[i]), zero_rotor.coriolis(q[i], qd[i]), atol=1e-12)
        # M(s4 = 3) - M(s4 = 2) = M(s4 = 2) - M(s4 = 1): linear in the mass scale
        np.testing.assert_allclose(single.mass_matrix(q[i]) - doubled.mass_matrix(q[i]),
                                   doubled.mass_matrix(q[i]) - model.mass_matrix(q[i]), atol=1e-12)


# -- evaluation paths ---------------------------------------------------------------------------------------------
def test_single_batch_and_torch_agree(model):
    rng = np.random.default_rng(6)
    q, qd, qdd = _states(model, rng, 16)
    tau = model.inverse_dynamics(q, qd, qdd)
    gen = generated_urdf_module(model.robot)
    pt = torch.tensor(model.params.array)
    tq, tqd, tqdd, ttau = (torch.as_tensor(x) for x in (q, qd, qdd, tau))
    cases = {
        "mass_matrix": ((q,), model.mass_matrix, lambda: gen.mass_matrix(tq, pt, torch)),
        "coriolis": ((q, qd), model.coriolis, lambda: gen.coriolis(tq, tqd, pt, torch)),
        "gravity": ((q,), model.gravity, lambda: gen.gravity(tq, pt, torch)),
        "bias": ((q, qd), model.bias, lambda: gen.bias(tq, tqd, pt, torch)),
        "inverse_dynamics": ((q, qd, qdd), model.inverse_dynamics, lambda: gen.inverse_dynamics(tq, tqd, tqdd, pt,
                                                                                                torch)),
        "forward_dynamics": ((q, qd, tau), model.forward_dynamics, lambda: gen.forward_dynamics(tq, tqd, ttau, pt,
                                                                                                torch)),
        "potential": ((q,), model.potential_energy, lambda: gen.potential(tq, pt, torch)),
    }
    for name, (args, method, torch_call) in cases.items():
        batch = method(*args)
        single = np.array([method(*(a[i] for a in args)) for i in range(len(q))])
        scale = np.abs(batch).max()
        np.testing.assert_allclose(single, batch, rtol=0, atol=1e-12 * scale, err_msg=name)
        np.testing.assert_allclose(torch_call().numpy(), batch, rtol=0, atol=1e-12 * scale, err_msg=name)
    np.testing.assert_allclose(model.forward_dynamics(q, qd, tau), qdd, rtol=0, atol=1e-9 * np.abs(qdd).max())
    m, h = model.mass_matrix_and_bias(q, qd)
    np.testing.assert_allclose(m, model.mass_matrix(q), atol=1e-12 * np.abs(m).max())
    np.testing.assert_allclose(h, model.bias(q, qd), atol=1e-12 * np.abs(h).max())
    # one configuration with a batch of speeds broadcasts
    np.testing.assert_allclose(model.bias(q[0], qd), [model.bias(q[0], x) for x in qd], atol=1e-12 * scale)
    # per-arm parameters in torch (B, P)
    p_rows = torch.tensor(np.stack([model.params.array] * len(q)))
    np.testing.assert_allclose(gen.mass_matrix(tq, p_rows, torch).numpy(), model.mass_matrix(q), atol=1e-12)


def test_backends_run_it(model, reference):
    rng = np.random.default_rng(8)
    q0 = model.limits.sample_positions(rng, 3) * 0.5
    tau = model.gravity(q0)
    results = []
    for m in (model, reference):
        backend = AnalyticBackend(m, dt=1e-3, integrator="rk4")
        backend.reset(q0[0])
        for _ in range(20):
            backend.step(tau[0])
        results.append(backend.state())
    np.testing.assert_allclose(results[0][0], results[1][0], rtol=0, atol=1e-11)
    np.testing.assert_allclose(results[0][1], results[1][1], rtol=0, atol=1e-8)
    batch = AnalyticBackend(model, dt=1e-3, integrator="rk4")
    batch.reset(q0)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        tb = TorchBatchedBackend(model, n_arms=3, dt=1e-3, integrator="rk4")
        tb.reset(q0)
        for _ in range(20):
            batch.step(tau)
            tb.step(tau)
    finally:
        torch.set_num_threads(threads)
    np.testing.assert_allclose(tb.q.numpy(), batch.state()[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(tb.qd.numpy(), batch.state()[1], rtol=0, atol=1e-10)


# -- the checked-in code ------------------------------------------------------------------------------------------
def _checked_in_functions(robot: str) -> dict[str, str]:
    path = generated_urdf_module(robot).__file__
    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    tree = ast.parse(text)
    return {fn.name: "".join(f"@{ast.unparse(d)}\n" for d in fn.decorator_list) + ast.get_source_segment(text, fn)
            + "\n" for fn in tree.body if isinstance(fn, ast.FunctionDef)}


def test_plant_and_urdf_inertia_tensors_agree(robot):
    """The generated code uses the PyBullet plant's inertia tensors (urdf_symbolic's docstring); they are the
    URDF's to within PyBullet's diagonalisation threshold."""
    plant, urdf = serial_chain(robot), serial_chain(robot, inertia="urdf")
    for a, b in zip(plant.link + plant.fixed, urdf.link + urdf.fixed, strict=True):
        assert a.mass == b.mass
        np.testing.assert_array_equal(a.h, b.h)
        np.testing.assert_allclose(a.K, b.K, rtol=0, atol=1e-7 * max(np.abs(b.K).max(), 1e-300))


def test_checked_in_code_matches_its_urdf_and_yaml(robot):
    """Cheap check of both robots: the generated module records the sha256 of the URDF and yaml it was derived
    from, the gravity and the nominal rotor inertia; a changed URDF or yaml fails here until regenerated."""
    gen = generated_urdf_module(robot)
    _, meta = resolve_robot(robot)
    assert gen.URDF_FINGERPRINT == urdf_fingerprint(robot), "re-run python -m armbench.envs.dynamics.urdf_symbolic"
    assert gen.GRAVITY == robot_gravity(robot, meta)
    assert gen.ROTOR_NOMINAL == tuple(rotor_inertia_from_meta(meta, 6).tolist())


def test_checked_in_code_matches_a_fresh_derivation():
    """Re-derives the P-Rob's first generated functions (M, G, V, bias: the generator prints the functions in a
    fixed order, so a prefix is reproduced exactly) and compares their source text with the checked-in module.
    Only one robot and a prefix, because the whole module (C from the Christoffel symbols, the fused forward
    dynamics) takes tens of seconds of CPU per robot to derive, too slow for this file; the prefix exercises the
    URDF reading, the body frames, the composite rigid body and Newton–Euler recursions, the exact derivative and
    the printing, and :func:`test_checked_in_code_matches_its_urdf_and_yaml` covers both robots' inputs."""
    robot_name = "prob"
    fresh, _ = function_sources(robot_name, ["mass_matrix", "gravity", "potential", "bias"])
    checked_in = _checked_in_functions(robot_name)
    unpack = re.compile(r"^    ms1, .* = k$", re.MULTILINE)
    for name, src in fresh.items():
        assert name in checked_in, name
        assert unpack.sub(f"    {CONSTANTS_UNPACK} = k", checked_in[name]) == src, (
            f"{robot_name}: {name} differs from a fresh derivation; re-run the generator "
            "(python -m armbench.envs.dynamics.urdf_symbolic)")


_INTERPRETED = """
import sys, numpy as np
from armbench.envs.dynamics.urdf_generated import load_generated_urdf_model
m = load_generated_urdf_model(sys.argv[1])
rng = np.random.default_rng(11)
q, qd, tau = rng.normal(size=(3, 20, 6))
np.save(sys.argv[2], np.concatenate([m.forward_dynamics(q, qd, tau).ravel(), m.mass_matrix(q[0]).ravel(),
                                     m.bias(q[1], qd[1]), m.mass_matrix_and_bias(q, qd)[1].ravel()]))
"""


def test_compiled_code_gives_the_interpreted_bits(robot, tmp_path):
    """The numba-compiled kernels (no fastmath) and the same generated code run as plain Python
    (``NUMBA_DISABLE_JIT=1``, in a subprocess) agree bit for bit, one state and batches."""
    import os
    import subprocess
    import sys

    path = tmp_path / "interpreted.npy"
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    subprocess.run([sys.executable, "-c", _INTERPRETED, robot, str(path)], check=True, env=env, timeout=300)
    m = load_generated_urdf_model(robot)
    rng = np.random.default_rng(11)
    q, qd, tau = rng.normal(size=(3, 20, 6))
    compiled = np.concatenate([m.forward_dynamics(q, qd, tau).ravel(), m.mass_matrix(q[0]).ravel(),
                               m.bias(q[1], qd[1]), m.mass_matrix_and_bias(q, qd)[1].ravel()])
    np.testing.assert_array_equal(compiled, np.load(path))
