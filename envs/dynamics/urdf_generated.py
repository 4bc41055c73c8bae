"""The URDF model as generated code: the exact rigid-body dynamics of the URDF plus rotor inertia, no PyBullet.

:class:`GeneratedUrdfModel` computes the same ``M = M_rb + diag(rotor)``, ``C``, ``G``, bias and potential as
:class:`~armbench.envs.dynamics.urdf_model.UrdfRobotModel` (same parameters ``mass_scale_1..6``, ``rotor_1..6``,
limits and gravity; agreement ~1e-15 relative) from the checked-in modules ``_generated_urdf_<robot>.py`` that
:mod:`armbench.envs.dynamics.urdf_symbolic` derives from the URDF (unrolled composite rigid body and Newton–Euler
algorithms; C from the Christoffel symbols of M; G = ∂V/∂q). The parameters are runtime arguments of the generated
code, so :meth:`~GeneratedUrdfModel.with_params` costs nothing.

Conventions: SI units, radians; ``M(q) q̈ + C(q, q̇) q̇ + G(q) = τ``; gravity along −z of the base frame. Every
method takes one state ``(n,)`` or a batch ``(B, n)``; both run the generated code compiled by numba
(:mod:`armbench.envs.dynamics.jit`: a loop over the states of the one-state code, no array temporaries).
It is a :class:`~armbench.envs.dynamics.seed_model.SymbolicRobotModel`, so the torch batched backend and the torch
control laws accept it: :meth:`~GeneratedUrdfModel.torch_functions` gives ``(mass_matrix, bias)`` on tensors.

The module also holds the URDF reading the generator uses (:func:`parse_urdf`, ``xml.etree``: joint origins, axes,
types and limits, link inertials), so that loading the model needs neither sympy nor PyBullet.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import math
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
from armbench.core.robots import check_robot
from armbench.envs.dynamics.base import JointLimits, ParameterSet
from armbench.envs.dynamics.seed_model import SymbolicRobotModel
from armbench.envs.dynamics.urdf_model import (
    JOINT_NAMES,
    limits_with_overrides,
    nominal_parameters,
    resolve_robot,
)

__all__ = ["STEP_KERNELS", "GeneratedUrdfModel", "generated_urdf_module", "load_generated_urdf_model", "parse_urdf",
           "urdf_joint_limits"]



# -- URDF ------------------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class UrdfInertial:
    """A link's inertial data in the link frame: mass (kg), centre of mass ``com`` (m) and inertia tensor
    ``inertia`` about the centre of mass (kg·m², 3×3, already rotated by the inertial origin's rpy)."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray


@dataclasses.dataclass(frozen=True)
class UrdfJoint:
    """A joint: ``xyz`` (m) and ``rpy`` (rad) of its origin in the parent link frame, unit ``axis``, and its
    ``<limit>`` as ``(lower, upper, velocity, effort)`` (rad, rad, rad/s, N·m; ``None`` if absent)."""

    name: str
    type: str
    parent: str
    child: str
    xyz: np.ndarray
    rpy: np.ndarray
    axis: np.ndarray
    limit: tuple[float, float, float, float] | None = None


@dataclasses.dataclass(frozen=True)
class UrdfRobot:
    """The kinematic tree of a URDF: inertial data per link (``None``: no ``<inertial>``) and the joints."""

    name: str
    root: str
    links: dict[str, UrdfInertial | None]
    joints: list[UrdfJoint]


def rpy_matrix(rpy: Sequence[float]) -> np.ndarray:
    """The rotation of URDF roll-pitch-yaw angles (rad): ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp_, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    ry = np.array([[cp, 0.0, sp_], [0.0, 1.0, 0.0], [-sp_, 0.0, cp]])
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return rz @ ry @ rx


def _floats(text: str | None, n: int, what: str, default: str) -> np.ndarray:
    vals = (default if text is None else text).split()
    if len(vals) != n:
        raise ValueError(f"URDF {what}: expected {n} numbers, got {text!r}")
    return np.array([float(v) for v in vals])


def _origin(el: ET.Element | None) -> tuple[np.ndarray, np.ndarray]:
    if el is None:
        return np.zeros(3), np.zeros(3)
    return _floats(el.get("xyz"), 3, "origin xyz", "0 0 0"), _floats(el.get("rpy"), 3, "origin rpy", "0 0 0")


def parse_urdf(path: str | Path) -> UrdfRobot:
    """The links' inertial data and the joints of a URDF file."""
    root = ET.parse(str(path)).getroot()
    links: dict[str, UrdfInertial | None] = {}
    for el in root.findall("link"):
        inertial = el.find("inertial")
        if inertial is None:
            links[el.get("name")] = None
            continue
        xyz, rpy = _origin(inertial.find("origin"))
        mass_el, it = inertial.find("mass"), inertial.find("inertia")
        mass = 0.0 if mass_el is None else float(mass_el.get("value"))
        i = {k: float(it.get(k, 0.0)) if it is not None else 0.0 for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        tensor = np.array([[i["ixx"], i["ixy"], i["ixz"]], [i["ixy"], i["iyy"], i["iyz"]],
                           [i["ixz"], i["iyz"], i["izz"]]])
        r = rpy_matrix(rpy)
        links[el.get("name")] = UrdfInertial(mass, xyz, r @ tensor @ r.T if np.any(rpy) else tensor)
    joints = []
    for el in root.findall("joint"):
        xyz, rpy = _origin(el.find("origin"))
        axis = _floats(el.find("axis").get("xyz") if el.find("axis") is not None else None, 3, "axis", "1 0 0")
        norm = float(np.linalg.norm(axis))
        if el.get("type") != "fixed" and not norm > 0:
            raise ValueError(f"{path}: joint {el.get('name')!r} has a zero axis")
        lim = el.find("limit")
        limit = None if lim is None else tuple(float(lim.get(k, 0.0)) for k in ("lower", "upper", "velocity", "effort"))
        joints.append(UrdfJoint(el.get("name"), el.get("type"), el.find("parent").get("link"),
                                el.find("child").get("link"), xyz, rpy, axis / norm if norm > 0 else axis, limit))
    children = {j.child for j in joints}
    roots = [name for name in links if name not in children]
    if len(roots) != 1:
        raise ValueError(f"{path}: expected one root link, got {roots}")
    return UrdfRobot(root.get("name", ""), roots[0], links, joints)



def generated_urdf_module(robot: str) -> ModuleType:
    """The checked-in generated module of ``robot`` (``armbench.envs.dynamics._generated_urdf_<robot>``)."""
    check_robot(robot)
    return importlib.import_module(f"armbench.envs.dynamics._generated_urdf_{robot}")


def urdf_joint_limits(robot: str) -> JointLimits:
    """The joint limits :class:`~armbench.envs.dynamics.urdf_model.UrdfRobotModel` uses: the URDF's ``<limit>``
    tags (rad, rad/s, N·m), overridden by the robot yaml's position, velocity and torque limits where it has them."""
    path, meta = resolve_robot(robot)
    joints = {j.name: j for j in parse_urdf(path).joints}
    missing = [jn for jn in JOINT_NAMES if joints.get(jn) is None or joints[jn].limit is None]
    if missing:
        raise ValueError(f"{path}: joints {missing} have no <limit>")
    rows = np.array([joints[jn].limit for jn in JOINT_NAMES], dtype=np.float64)
    return limits_with_overrides(rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3], meta)


#: integrator -> the generated module's fused batch step (:meth:`GeneratedUrdfModel.step_kernel`)
STEP_KERNELS = {"rk4": "rk4_step_batch", "semi-implicit-euler": "semi_implicit_euler_step_batch"}


@functools.cache
def _robot_data(robot: str) -> tuple[ParameterSet, JointLimits, Path]:
    """Nominal parameters, joint limits and URDF path of ``robot`` (all immutable; read once per process)."""
    return nominal_parameters(robot), urdf_joint_limits(robot), resolve_robot(robot)[0]


class GeneratedUrdfModel(SymbolicRobotModel):
    """The URDF's exact rigid-body dynamics plus ``diag(rotor_1..6)`` from generated code (module docstring).

    :param robot: ``"puma560"`` or ``"prob"``.
    :param params: a :class:`ParameterSet` with ``mass_scale_1..6`` (factors on link i's mass and inertia, > 0) and
        ``rotor_1..6`` (kg·m², ≥ 0), as :func:`~armbench.envs.dynamics.urdf_model.nominal_parameters` gives
        (default: that nominal set).

    Methods: the :class:`~armbench.envs.dynamics.base.RobotModel` ones (``mass_matrix``, ``coriolis``, ``gravity``,
    ``bias``, ``forward_dynamics``, ``inverse_dynamics``, ``potential_energy``, ``energy``, ``with_params``), all
    from generated code, plus ``mass_matrix_and_bias`` (one pass), ``mass_matrix_bias_into`` (unchecked, in place),
    ``rigid_body_mass_matrix``, ``torch_functions`` and ``torch_forward_dynamics``. Attributes beside the RobotModel
    ones: ``g`` (m/s²), ``urdf_path`` (the packaged URDF), ``rotor`` (kg·m², shape (n,)).
    """

    def __init__(self, robot: str, params: ParameterSet | None = None):
        gen = generated_urdf_module(robot)
        nominal, limits, urdf_path = _robot_data(robot)
        if params is None:
            params = nominal
        elif tuple(params.names) != nominal.names:
            raise ValueError(f"urdf model parameters must be {list(nominal.names)}, got {list(params.names)}")
        n = int(gen.N_DOF)
        scale = [params[f"mass_scale_{i}"] for i in range(1, n + 1)]
        if any(not s > 0 for s in scale):
            raise ValueError(f"mass_scale_1..{n} must be positive, got {scale}")
        rotor = np.array([params[f"rotor_{i}"] for i in range(1, n + 1)])
        if np.any(rotor < 0):
            raise ValueError(f"rotor_1..{n} must be non-negative (kg·m²), got {rotor.tolist()}")
        super().__init__(robot, gen, params, limits, source="urdf")
        self.g = float(gen.GRAVITY)
        self.urdf_path: Path = urdf_path
        self.rotor = rotor
        self._k = np.array(gen.constants_floats(params.array.tolist()), dtype=np.float64)
        self._single_shape = (n,)
        n_, m_ = (n,), (n, n)
        self._out_shapes = {"mass_matrix": (m_,), "gravity": (n_,), "potential": ((),), "bias": (n_,),
                            "inverse_dynamics": (n_,), "mass_matrix_and_bias": (m_, n_), "forward_dynamics": (n_,),
                            "coriolis": (m_,)}
        self._one = {fn: getattr(gen, fn + "_one") for fn in self._out_shapes}
        self._mass_batch, self._bias_batch = gen.mass_matrix_batch, gen.bias_batch

    def with_params(self, params: ParameterSet) -> GeneratedUrdfModel:
        return GeneratedUrdfModel(self.robot, params)

    @property
    def constants(self) -> np.ndarray:
        """``k = constants_floats(p)`` of this parameter set, the constant vector every compiled kernel takes
        (a copy, float64, shape (K,))."""
        return self._k.copy()

    def step_kernel(self, integrator: str) -> Callable[..., int]:
        """The compiled batch step ``kernel(q, qd, tau, h, k, vmax, alive) -> int`` of ``integrator`` (``"rk4"`` or
        ``"semi-implicit-euler"``): one step of ``h`` s of every live arm of a batch, in place on ``q``, ``qd``
        (B, n), with ``tau`` (B, n, N·m) held and ``k`` of shape (1, K) (this model's :attr:`constants` for every
        arm) or (B, K) (one parameter set per arm); each arm gets the bits of
        :class:`~armbench.envs.backends.AnalyticBackend` on this model. An arm whose new state is not finite or has
        some ``|qd_i| > vmax_i`` (rad/s) keeps its state and gets ``alive[b] = False``; returns how many did."""
        name = STEP_KERNELS.get(integrator) if isinstance(integrator, str) else None
        if name is None:
            raise ValueError(f"unknown integrator {integrator!r}; accepted: {list(STEP_KERNELS)}")
        return getattr(self._gen, name)

    # -- evaluation ------------------------------------------------------------------------------------------
    def _arrays(self, names: tuple[str, ...], values: tuple[Any, ...]) -> list[np.ndarray]:
        """The inputs as writable C-contiguous float64 arrays of one shape, (n,) or (B, n) (the compiled kernels
        take exactly that type: any other layout would compile another specialisation)."""
        out = []
        for name, v in zip(names, values, strict=True):
            a = v if type(v) is np.ndarray and v.dtype == np.float64 else np.asarray(v, dtype=np.float64)
            if a.ndim not in (1, 2) or a.shape[-1] != self.n_dof:
                raise ValueError(f"{self.robot}: {name} must have shape ({self.n_dof},) or (B, {self.n_dof}), got "
                                 f"shape {a.shape}")
            out.append(a)
        if len({a.shape for a in out}) > 1:  # one configuration with a batch of speeds/torques, or similar
            out = list(np.broadcast_arrays(*out))
        return [a if a.flags.c_contiguous and a.flags.writeable else np.array(a) for a in out]

    def _eval(self, fn: str, names: tuple[str, ...], *values: Any) -> tuple[np.ndarray, ...]:
        """The outputs of the generated ``fn_one`` kernel on one state (shapes as declared) or of ``fn_batch`` on a
        batch (B, ...)."""
        for v in values:  # fast path: one state as float64 arrays of shape (n,)
            if type(v) is not np.ndarray or v.shape != self._single_shape or v.dtype != np.float64:
                break
        else:
            out = self._one[fn](*values, self._k)
            return out if type(out) is tuple else (out,)
        arrays = self._arrays(names, values)
        single = arrays[0].ndim == 1
        if single:
            arrays = [a.reshape(1, self.n_dof) for a in arrays]
        n_states = arrays[0].shape[0]
        outs = tuple(np.empty((n_states, *shape)) for shape in self._out_shapes[fn])
        getattr(self._gen, fn + "_batch")(*arrays, self._k, *outs)
        return tuple(o[0] for o in outs) if single else outs

    def _array(self, fn: str, names: tuple[str, ...], *values: Any) -> np.ndarray:
        return self._eval(fn, names, *values)[0]

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) = M_rb(q) + diag(rotor), kg·m², shape (n, n) or (B, n, n)."""
        return self._array("mass_matrix", ("q",), q)

    def rigid_body_mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M_rb(q) of the URDF alone (without rotor inertia), kg·m²."""
        return self.mass_matrix(q) - np.diag(self.rotor)

    def coriolis(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C(q, q̇) from the Christoffel symbols of M (dM/dt − 2C skew-symmetric), N·m·s."""
        return self._array("coriolis", ("q", "qd"), q, qd)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """G(q) = ∂V/∂q, N·m."""
        return self._array("gravity", ("q",), q)

    def bias(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """h = C(q, q̇) q̇ + G(q), N·m (Newton–Euler)."""
        return self._array("bias", ("q", "qd"), q, qd)

    def mass_matrix_and_bias(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(M(q), h(q, q̇))`` in one pass (kg·m², N·m)."""
        return self._eval("mass_matrix_and_bias", ("q", "qd"), q, qd)

    def mass_matrix_bias_into(self, q: np.ndarray, qd: np.ndarray, m: np.ndarray, h: np.ndarray) -> None:
        """M(q) into ``m`` (B, n, n; kg·m²) and h(q, q̇) into ``h`` (B, n; N·m), bit for bit :meth:`mass_matrix`
        and :meth:`bias` (two compiled passes: :meth:`mass_matrix_and_bias`'s single pass rounds h differently).
        No checks, no allocation: ``q``, ``qd`` writable C-contiguous float64 (B, n), for a controller's inner
        loop (one state: ``q[None]``)."""
        self._mass_batch(q, self._k, m)
        self._bias_batch(q, qd, self._k, h)

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """τ = M(q) q̈ + C(q, q̇) q̇ + G(q), N·m (Newton–Euler, plus rotor·q̈)."""
        return self._array("inverse_dynamics", ("q", "qd", "qdd"), q, qd, qdd)

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q̈ = M(q)⁻¹ (τ − C(q, q̇) q̇ − G(q)), rad/s² (M and h in one pass, unrolled LDLᵀ solve)."""
        return self._array("forward_dynamics", ("q", "qd", "tau"), q, qd, tau)

    def potential_energy(self, q: np.ndarray) -> np.ndarray:
        """V(q) = g Σ m z over the non-base links, J (zero of z at the base frame), as UrdfRobotModel."""
        out = self._array("potential", ("q",), q)
        return np.float64(out) if np.ndim(out) == 0 else out

    # -- torch -----------------------------------------------------------------------------------------------
    def torch_forward_dynamics(self) -> Callable[..., Any]:
        """``forward_dynamics(q, qd, tau, p)`` on torch tensors (shape (..., n); p of shape (P,) or (..., P)),
        differentiable: the generated M, bias and unrolled LDLᵀ solve."""
        import torch

        gen = self._gen

        def forward_dynamics(q, qd, tau, p):
            return gen.forward_dynamics(q, qd, tau, p, torch)

        return forward_dynamics


def load_generated_urdf_model(robot: str, params: ParameterSet | None = None) -> GeneratedUrdfModel:
    """The URDF model of ``robot`` (plus its rotor inertia) from generated code (see :class:`GeneratedUrdfModel`)."""
    return GeneratedUrdfModel(robot, params)
