"""The exact rigid-body model of a robot's URDF, computed by a private PyBullet instance, plus rotor inertia.

:class:`UrdfRobotModel` is the plant's own model: the PyBullet backend
(:class:`armbench.envs.backends.PyBulletBackend`) integrates ``(M_rb(q) + diag(Im)) q̈ + h(q, q̇) = τ`` and this
model returns exactly that ``M = M_rb + diag(Im)`` and ``h``.

How each term is computed (one private ``p.DIRECT`` client per model, never shared with a simulation):

- ``M_rb(q)``: ``p.calculateMassMatrix`` (composite rigid body algorithm on the URDF's inertial data);
  ``mass_matrix`` adds ``diag(rotor_1..6)``.
- ``h(q, q̇) = C q̇ + G``: ``p.calculateInverseDynamics(q, q̇, 0)`` (recursive Newton–Euler), exact;
  ``G(q)``: the same with ``q̇ = 0``.
- ``C(q, q̇)``: from the Christoffel symbols of the first kind of ``M``,
  ``C_ij = Σ_k ½ (∂M_ij/∂q_k + ∂M_ik/∂q_j − ∂M_jk/∂q_i) q̇_k``, with ``∂M/∂q_k`` by the fourth-order central
  difference ``(−M(q+2he) + 8M(q+he) − 8M(q−he) + M(q−2he)) / 12h`` of ``calculateMassMatrix``
  (``h`` = :data:`FD_STEP` = 1e-3 rad: truncation ~h⁴/30 ≈ 3e-14, rounding ~1.5 ε/h ≈ 3e-13, relative to |M|). By
  construction ``dM/dt − 2C`` is exactly skew-symmetric for the differentiated ``M``, and ``C q̇`` agrees with
  the exact Newton–Euler ``h − G`` to ~1e-12 relative. Rotor inertia is constant, so it adds nothing to ``C``.
- ``V(q) = g Σ m_i z_i``: the centres of mass of all links (``p.getLinkStates``), up to a constant.

Parameters (:attr:`UrdfRobotModel.params`): ``mass_scale_1..6`` multiply the mass *and* the inertia tensor
of link i (applied with ``changeDynamics(mass=…, localInertiaDiagonal=…)``, which keeps the centre of mass and
the principal axes); ``rotor_1..6`` are the rotor inertias reflected to the joints, kg·m². Their nominal values
are 1.0 and the robot yaml's ``rotor_inertia``.

Gravity: ``gravity`` in the robot's yaml (m/s²) if it has one, else :data:`DEFAULT_GRAVITY` of the robot
(the constant its seed model was derived with: 9.81 for the PUMA 560, 9.8 for the P-Rob).

Single states ``(n,)`` or batches ``(B, n)`` (batches loop over rows: this model is for reference and
verification, not for speed).
"""

from __future__ import annotations

import importlib.resources
import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from armbench.core.robots import check_robot
from armbench.envs.dynamics.base import JointLimits, Parameter, ParameterSet, RobotModel

#: gravitational acceleration per robot, m/s², when the robot's yaml does not give ``gravity``
DEFAULT_GRAVITY = {"puma560": 9.81, "prob": 9.8}
#: step of the fourth-order central difference for ∂M/∂q, rad
FD_STEP = 1e-3
#: names of the revolute joints, in order
JOINT_NAMES = tuple(f"joint{i}" for i in range(1, 7))

_TORQUE_KEYS = ("torque_limit", "torque_limits", "peak_torque", "max_torque", "effort", "torque")
_VELOCITY_KEYS = ("velocity_limit", "velocity_limits", "max_velocity", "velocity")


def robot_files(robot: str) -> tuple[Path, Path]:
    """``(urdf, yaml)`` paths of a packaged robot (``armbench/envs/robots/<robot>.urdf`` and ``.yaml``)."""
    check_robot(robot)
    base = importlib.resources.files("armbench.envs") / "robots"
    urdf, meta = Path(str(base / f"{robot}.urdf")), Path(str(base / f"{robot}.yaml"))
    if not urdf.is_file():
        raise FileNotFoundError(f"the URDF of {robot!r} is missing: {urdf}")
    return urdf, meta


def load_robot_meta(yaml_path: Path | str | None) -> dict[str, Any]:
    """The robot's yaml as a dict (empty if there is none)."""
    if yaml_path is None or not Path(yaml_path).is_file():
        return {}
    import yaml

    with open(yaml_path, encoding="utf-8") as fh:
        data = yaml.safe_load(fh) or {}
    if not isinstance(data, dict):
        raise ValueError(f"{yaml_path}: expected a mapping at the top level, got {type(data).__name__}")
    return data


def _find_vector(meta: dict[str, Any], keys: Sequence[str], n: int) -> np.ndarray | None:
    """The first of ``keys`` found in ``meta`` (or in ``meta['limits']``) as an ``(n,)`` array."""
    for scope in (meta, meta.get("limits") if isinstance(meta.get("limits"), dict) else {}):
        for k in keys:
            if k in scope and scope[k] is not None:
                arr = np.asarray(scope[k], dtype=np.float64).reshape(-1)
                if arr.shape != (n,):
                    raise ValueError(f"robot yaml: {k!r} must list {n} numbers, got {scope[k]!r}")
                return arr
    return None


def resolve_robot(robot: str, urdf_path: str | Path | None = None) -> tuple[Path, dict[str, Any]]:
    """The URDF path and yaml metadata of ``robot`` (``urdf_path`` overrides the packaged file; its yaml is
    the file of the same name with a ``.yaml`` suffix, if present)."""
    if urdf_path is None:
        urdf, meta_path = robot_files(robot)
    else:
        urdf = Path(urdf_path)
        if not urdf.is_file():
            raise FileNotFoundError(f"URDF not found: {urdf}")
        meta_path = urdf.with_suffix(".yaml")
    return urdf, load_robot_meta(meta_path)


def robot_gravity(robot: str, meta: dict[str, Any]) -> float:
    """Gravitational acceleration (m/s², positive) of ``robot``: the yaml's ``gravity`` or the seed's value."""
    g = meta.get("gravity", DEFAULT_GRAVITY.get(robot, 9.81))
    g = float(np.linalg.norm(g)) if isinstance(g, (list, tuple)) else float(g)
    if not math.isfinite(g) or g < 0:
        raise ValueError(f"gravity must be a non-negative number of m/s², got {g!r}")
    return g


def rotor_inertia_from_meta(meta: dict[str, Any], n: int) -> np.ndarray:
    """The yaml's ``rotor_inertia`` (kg·m², reflected to the joints), zeros if absent."""
    arr = _find_vector(meta, ("rotor_inertia",), n)
    return np.zeros(n) if arr is None else arr


def mass_matrix_partials(
    mass_matrix: Callable[[list[float]], np.ndarray], q: Sequence[float], step: float = FD_STEP
) -> np.ndarray:
    """``D[k] = ∂M/∂q_k`` (shape (n, n, n)) of ``mass_matrix`` (a function of one configuration as a list of n
    floats, rad, returning the (n, n) matrix) at ``q``, by the fourth-order central difference
    ``(−M(q+2he) + 8M(q+he) − 8M(q−he) + M(q−2he)) / 12h`` with ``h = step`` (rad)."""
    n, h = len(q), step
    out = np.empty((n, n, n))
    for k in range(n):
        m = []
        for s in (2.0, 1.0, -1.0, -2.0):
            qs = list(q)
            qs[k] += s * h
            m.append(mass_matrix(qs))
        out[k] = (8.0 * (m[1] - m[2]) - (m[0] - m[3])) / (12.0 * h)
    return out


def christoffel_coriolis(d: np.ndarray, qd: Sequence[float]) -> np.ndarray:
    """The Coriolis matrix ``C_ij = Σ_k ½ (∂M_ij/∂q_k + ∂M_ik/∂q_j − ∂M_jk/∂q_i) q̇_k`` (N·m·s, shape (n, n)) from
    ``d[k, i, j] = ∂M_ij/∂q_k`` (shape (n, n, n), e.g. :func:`mass_matrix_partials`) and the joint speeds ``qd``
    (rad/s). ``dM/dt − 2C`` is skew-symmetric by construction for the ``M`` whose partials ``d`` are."""
    v = np.asarray(qd)
    mdot = np.einsum("kij,k->ij", d, v)
    return 0.5 * (mdot + np.einsum("jik,k->ij", d, v) - np.einsum("ijk,k->ij", d, v))


class PyBulletArm:
    """A fixed-base arm loaded into its own PyBullet ``DIRECT`` client (inertia from the URDF file).

    :param urdf: URDF path. :param gravity: m/s², along −z. :param mass_scale: per-link factors on mass and
    inertia (length n), applied before any dynamics query (PyBullet caches its inverse-dynamics tree on the
    first query, so inertial data must not change afterwards).
    """

    def __init__(self, urdf: Path | str, gravity: float, mass_scale: Sequence[float] | None = None):
        import pybullet as p

        self.p = p
        self.client = p.connect(p.DIRECT)
        if self.client < 0:
            raise RuntimeError("could not start a PyBullet DIRECT client")
        cid = self.client
        try:
            self.body = p.loadURDF(
                str(urdf), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid
            )
            p.setGravity(0.0, 0.0, -float(gravity), physicsClientId=cid)
            names = {}
            self.link_names: dict[str, int] = {}
            info = [p.getJointInfo(self.body, j, physicsClientId=cid) for j in range(p.getNumJoints(self.body,
                                                                                                  physicsClientId=cid))]
            for row in info:
                names[row[1].decode()] = row
                self.link_names[row[12].decode()] = row[0]
            missing = [jn for jn in JOINT_NAMES if jn not in names]
            if missing:
                raise ValueError(f"{urdf}: missing joints {missing}; expected revolute {list(JOINT_NAMES)}")
            self.joints = [names[jn][0] for jn in JOINT_NAMES]
            movable = [row[0] for row in info if row[2] != p.JOINT_FIXED]
            if movable != self.joints or any(names[jn][2] != p.JOINT_REVOLUTE for jn in JOINT_NAMES):
                raise ValueError(
                    f"{urdf}: the movable joints must be exactly the revolute {list(JOINT_NAMES)} in order, "
                    f"got {[info[j][1].decode() for j in movable]}"
                )
            self.n = len(self.joints)
            self.joint_info = [names[jn] for jn in JOINT_NAMES]
            self.all_links = [row[0] for row in info]
            if mass_scale is not None:
                for j, s in zip(self.joints, mass_scale, strict=True):
                    if s != 1.0:
                        d = p.getDynamicsInfo(self.body, j, physicsClientId=cid)
                        p.changeDynamics(self.body, j, mass=d[0] * s, localInertiaDiagonal=[x * s for x in d[2]],
                                         physicsClientId=cid)
        except BaseException:
            p.disconnect(physicsClientId=cid)
            self.client = -1
            raise

    def close(self) -> None:
        if getattr(self, "client", -1) >= 0:
            try:
                if self.p.isConnected(physicsClientId=self.client):
                    self.p.disconnect(physicsClientId=self.client)
            except Exception:  # noqa: BLE001 - interpreter shutdown
                pass
            self.client = -1

    def __del__(self):
        self.close()

    def urdf_limits(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(lower, upper, velocity, effort)`` from the URDF's ``<limit>`` tags."""
        rows = np.array([[r[8], r[9], r[11], r[10]] for r in self.joint_info], dtype=np.float64)
        return rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3]


def limits_with_overrides(lower: np.ndarray, upper: np.ndarray, velocity: np.ndarray, effort: np.ndarray,
                          meta: dict[str, Any]) -> JointLimits:
    """The URDF's ``<limit>`` values (rad, rad/s, N·m) with the robot yaml's position, velocity and torque limits
    taking their place where the yaml gives them."""
    n = len(lower)
    scope = meta.get("position_limits") if isinstance(meta.get("position_limits"), dict) else meta
    lo, hi = _find_vector(scope, ("position_low", "lower"), n), _find_vector(scope, ("position_high", "upper"), n)
    v, t = _find_vector(meta, _VELOCITY_KEYS, n), _find_vector(meta, _TORQUE_KEYS, n)
    return JointLimits(lower if lo is None else lo, upper if hi is None else hi, velocity if v is None else v,
                       effort if t is None else t)


def default_urdf_parameters(rotor: Sequence[float], n: int = 6) -> ParameterSet:
    """Nominal parameters: ``mass_scale_i = 1`` and ``rotor_i`` from the yaml (no published tolerances)."""
    return ParameterSet(
        [Parameter(f"mass_scale_{i}", 1.0, 0.0, "", f"factor on the mass and inertia of link{i}")
         for i in range(1, n + 1)]
        + [Parameter(f"rotor_{i}", float(rotor[i - 1]), 0.0, "kg·m²", f"rotor inertia reflected to joint{i}")
           for i in range(1, n + 1)]
    )


class UrdfRobotModel(RobotModel):
    """The URDF's exact rigid-body dynamics (PyBullet) plus ``diag(rotor_1..6)`` (see the module docstring).

    :param robot: ``"puma560"`` or ``"prob"`` (names the packaged URDF/yaml and the default gravity).
    :param params: a :class:`ParameterSet` with ``mass_scale_1..6`` and ``rotor_1..6`` (default nominal).
    :param urdf_path: use this URDF instead of the packaged one (its yaml: same name, ``.yaml``).
    :param gravity: m/s²; default from the yaml or :data:`DEFAULT_GRAVITY`.
    """

    source = "urdf"

    def __init__(
        self,
        robot: str,
        params: ParameterSet | None = None,
        urdf_path: str | Path | None = None,
        gravity: float | None = None,
    ):
        self.robot = robot
        self.urdf_path, self.meta = resolve_robot(robot, urdf_path)
        self.g = robot_gravity(robot, self.meta) if gravity is None else float(gravity)
        n = len(JOINT_NAMES)
        self.n_dof = n
        nominal = default_urdf_parameters(rotor_inertia_from_meta(self.meta, n), n)
        if params is None:
            params = nominal
        elif tuple(params.names) != nominal.names:
            raise ValueError(f"urdf model parameters must be {list(nominal.names)}, got {list(params.names)}")
        self.params = params
        scale = [params[f"mass_scale_{i}"] for i in range(1, n + 1)]
        if any(not s > 0 for s in scale):
            raise ValueError(f"mass_scale_1..{n} must be positive, got {scale}")
        self.rotor = np.array([params[f"rotor_{i}"] for i in range(1, n + 1)])
        if np.any(self.rotor < 0):
            raise ValueError(f"rotor_1..{n} must be non-negative (kg·m²), got {self.rotor.tolist()}")
        self._arm = PyBulletArm(self.urdf_path, self.g, scale)
        self.limits = self._limits()
        a = self._arm
        self._masses = np.array(
            [a.p.getDynamicsInfo(a.body, j, physicsClientId=a.client)[0] for j in a.all_links]
        )
        self._zeros = [0.0] * n

    def _limits(self) -> JointLimits:
        return limits_with_overrides(*self._arm.urdf_limits(), self.meta)

    def close(self) -> None:
        """Disconnect the private PyBullet client."""
        self._arm.close()

    def with_params(self, params: ParameterSet) -> UrdfRobotModel:
        return UrdfRobotModel(self.robot, params, urdf_path=self.urdf_path, gravity=self.g)

    # -- helpers ---------------------------------------------------------------------------------------------
    def _vec(self, name: str, x: Any) -> np.ndarray:
        arr = np.asarray(x, dtype=np.float64)
        if arr.ndim not in (1, 2) or arr.shape[-1] != self.n_dof:
            raise ValueError(f"{self.robot}: {name} must have shape ({self.n_dof},) or (B, {self.n_dof}), "
                             f"got shape {arr.shape}")
        return arr

    def _rows(self, *arrays: np.ndarray):
        """Broadcast the inputs to a common leading shape and iterate over rows."""
        if all(a.ndim == 1 for a in arrays):
            return None, [tuple(a.tolist() for a in arrays)]
        b = max(a.shape[0] for a in arrays if a.ndim == 2)
        full = [np.broadcast_to(a, (b, self.n_dof)) for a in arrays]
        return b, [tuple(f[i].tolist() for f in full) for i in range(b)]

    def _rb_mass(self, q: list[float]) -> np.ndarray:
        a = self._arm
        return np.array(a.p.calculateMassMatrix(a.body, q, physicsClientId=a.client))

    def _id(self, q: list[float], qd: list[float], qdd: list[float]) -> np.ndarray:
        a = self._arm
        return np.array(a.p.calculateInverseDynamics(a.body, q, qd, qdd, physicsClientId=a.client))

    def _mass_derivatives(self, q: list[float]) -> np.ndarray:
        """``D[k] = ∂M/∂q_k`` by fourth-order central differences, shape (n, n, n)."""
        return mass_matrix_partials(self._rb_mass, q)

    # -- RobotModel ------------------------------------------------------------------------------------------
    def rigid_body_mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M_rb(q) of the URDF alone (without rotor inertia), kg·m²."""
        b, rows = self._rows(self._vec("q", q))
        out = np.array([self._rb_mass(r[0]) for r in rows])
        return out[0] if b is None else out

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) = M_rb(q) + diag(rotor), kg·m²."""
        return self.rigid_body_mass_matrix(q) + np.diag(self.rotor)

    def mass_matrix_derivatives(self, q: np.ndarray) -> np.ndarray:
        """∂M/∂q_k for k = 1…n, shape (n, n, n) or (B, n, n, n) (finite differences), kg·m²/rad."""
        b, rows = self._rows(self._vec("q", q))
        out = np.array([self._mass_derivatives(r[0]) for r in rows])
        return out[0] if b is None else out

    def coriolis(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C(q, q̇) from the Christoffel symbols of M (finite-difference ∂M/∂q), N·m·s."""
        b, rows = self._rows(self._vec("q", q), self._vec("qd", qd))
        out = []
        for qi, qdi in rows:
            out.append(christoffel_coriolis(self._mass_derivatives(qi), qdi))
        out = np.array(out)
        return out[0] if b is None else out

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """G(q), N·m (Newton–Euler with q̇ = q̈ = 0)."""
        b, rows = self._rows(self._vec("q", q))
        out = np.array([self._id(r[0], self._zeros, self._zeros) for r in rows])
        return out[0] if b is None else out

    def bias(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """h = C(q, q̇) q̇ + G(q), N·m, exactly (Newton–Euler with q̈ = 0)."""
        b, rows = self._rows(self._vec("q", q), self._vec("qd", qd))
        out = np.array([self._id(r[0], r[1], self._zeros) for r in rows])
        return out[0] if b is None else out

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """τ = M_rb q̈ + h + diag(rotor) q̈, N·m."""
        qdd = self._vec("qdd", qdd)
        b, rows = self._rows(self._vec("q", q), self._vec("qd", qd), qdd)
        out = np.array([self._id(r[0], r[1], r[2]) for r in rows])
        out = out[0] if b is None else out
        return out + self.rotor * qdd

    def potential_energy(self, q: np.ndarray) -> np.ndarray:
        """V(q) = g Σ m z_com over all links, J (zero of z at the base frame)."""
        a = self._arm
        p, cid = a.p, a.client
        b, rows = self._rows(self._vec("q", q))
        out = []
        for (qi,) in rows:
            for j, v in zip(a.joints, qi, strict=True):
                p.resetJointState(a.body, j, v, 0.0, physicsClientId=cid)
            states = p.getLinkStates(a.body, a.all_links, computeForwardKinematics=1, physicsClientId=cid)
            z = np.array([s[0][2] for s in states])
            out.append(self.g * float(self._masses @ z))
        out = np.array(out)
        return out[0] if b is None else out


def load_urdf_model(robot: str, params: ParameterSet | None = None) -> UrdfRobotModel:
    """The exact model of the packaged URDF of ``robot`` plus its rotor inertia (see :class:`UrdfRobotModel`)."""
    return UrdfRobotModel(robot, params)


def nominal_parameters(robot: str) -> ParameterSet:
    """The nominal parameter set of the URDF model of ``robot`` (``mass_scale_i`` = 1, ``rotor_i`` from its yaml),
    without starting a PyBullet client."""
    _, meta = resolve_robot(robot)
    return default_urdf_parameters(rotor_inertia_from_meta(meta, 6), 6)
