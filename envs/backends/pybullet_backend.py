"""The PyBullet plant: one arm from its URDF in a private ``DIRECT`` client, driven by joint torques.

What the plant integrates (PyBullet's Featherstone multibody, semi-implicit Euler with step ``dt``)::

    (M_rb(q) + diag(Im)) q̈ + h(q, q̇) = τ − D q̇ − F tanh(q̇ / v_s) + Jᵀ w

- ``M_rb, h``: the URDF's rigid-body mass matrix and bias (Coriolis, centrifugal, gravity), inertia from the
  file (``URDF_USE_INERTIA_FROM_FILE``), fixed base.
- ``Im``: rotor inertia reflected to the joints. PyBullet has no armature, so each step the applied torque is
  corrected with PyBullet's own ``M_rb`` (``calculateMassMatrix``) and ``h`` (``calculateInverseDynamics`` with
  q̈ = 0): ``q̈* = (M_rb + diag(Im))⁻¹ (τ' − h)`` and PyBullet is given ``τ_pb = τ' − diag(Im) q̈*``, whose
  rigid-body acceleration ``M_rb⁻¹(τ_pb − h)`` is exactly ``q̈*`` (measured: to ~1e-12 relative). ``τ'`` is
  the torque after damping, friction and the generalized force ``Jᵀ w`` of any pending external wrench (the
  plant's own response to ``applyExternalForce/Torque``, computed from the link poses). Cost: two PyBullet
  queries and a 6×6 Cholesky solve per step, written as straight-line Python (:func:`rotor_correction`), about
  half the time numpy/LAPACK takes on PyBullet's nested tuples; in all about 1.9× a bare PyBullet step
  (``benchmarks/bench_backends.py``).
- ``D``: viscous joint damping (N·m·s/rad), applied as a torque computed from q̇ at the start of the step
  (the same explicit form as PyBullet's own ``jointDamping``, which is set to 0 so the URDF's
  ``<dynamics damping>`` never acts twice).
- ``F``: Coulomb joint friction (N·m), as the smooth torque ``−F tanh(q̇/v_s)`` with ``v_s`` =
  ``friction_velocity`` (rad/s); a torque term keeps the plant a function of (q, q̇, τ) that the rotor
  correction and the analytic backend reproduce (PyBullet's constraint-based friction would not).
- PyBullet's default link damping (linear/angular 0.04) is set to 0 and its default velocity motors are
  disabled (``VELOCITY_CONTROL`` with force 0), so nothing else acts on the arm.

Rotor correction from the generated model (``rotor_model="generated"``, opt-in): M_rb + diag(Im) and h are
taken from the compiled generated URDF model (:class:`armbench.envs.dynamics.urdf_generated.GeneratedUrdfModel`
with this plant's ``mass_scale_i`` and rotor inertia) instead of PyBullet's two queries: ``q̈* =`` its forward
dynamics at ``τ'`` (plus ``Jᵀ w``), one compiled call. It agrees with PyBullet's own M_rb and h to ~1e-12
relative, so trajectories drift from the default's only by rounding that the dynamics amplifies (a few µrad over
a 5 s PUMA 560 episode, see ``benchmarks/bench_env.py``); they are not bit-identical. The generated model knows
neither a payload, another URDF nor another gravity: with any of these (and with locked joints) the PyBullet
queries are used (:attr:`PyBulletBackend.correction_source` says which). Without rotor inertia (and locks) there
is no correction at all, and the option changes nothing.

Joint limits of the URDF stay active (PyBullet enforces them with constraints), and PyBullet clamps every joint
speed to ``maxJointVelocity`` (100 rad/s by default): the plant equation above holds exactly only while no limit
constraint acts and the speeds stay below that clamp.

Gravity: the robot yaml's ``gravity`` (m/s²) or the value its seed model uses (9.81 m/s² for the PUMA 560,
9.8 m/s² for the P-Rob), see :func:`armbench.envs.dynamics.urdf_model.robot_gravity`.

Payload (``payload_mass`` = m > 0, kg): a point mass at the origin of ``ee_link``'s URDF frame, added to that link
at construction by one ``changeDynamics(mass=m_ee + m, localInertiaDiagonal=I_ee + I_p)`` call, before any
mass-matrix or inverse-dynamics query (PyBullet caches the inertial data at the first one; ``mass=`` alone would
reset the link's inertia). PyBullet wants a positive-definite inertia, so the payload gets that of a homogeneous
sphere of radius :data:`armbench.envs.dynamics.payload.PAYLOAD_RADIUS` (10 µm, ``I_p = 2/5 m r²``; negligible, and
:class:`armbench.envs.dynamics.payload.PayloadModel` can include it exactly). ``ee_link``'s own centre of mass must
be at its origin (true for both packaged URDFs), else ``ValueError``.

Locked joints (``locked_joints``, 0-based indices; set L, the others A): they stay exactly at their position of
the last :meth:`PyBulletBackend.reset` / :meth:`~PyBulletBackend.set_state` with zero speed, and the torque given
for them is ignored. Each step solves the reduced dynamics of the active joints,
``(M_AA + diag(Im_A)) q̈*_A = τ'_A − h_A`` (h with q̇_L = 0, external wrenches included), by a straight-line
Cholesky on the sub-block (:func:`locked_rotor_correction`), and gives PyBullet ``τ_pb = M_rb [q̈*_A; 0] + h``
(on the active rows written ``τ'_A − diag(Im_A) q̈*_A``): PyBullet's rigid-body acceleration is then exactly
``q̈*_A`` on the active joints and 0 on the locked ones, i.e. the torque on a locked joint is the one that holds it
(no motor constraint is involved). PyBullet's acceleration of a locked joint is zero only up to rounding (~1e-12
relative), so after each step the locked joints are put back exactly (``resetJointState`` to the held position
with speed 0): they never creep. Cost: the two queries of the rotor correction (needed even without rotor inertia)
plus one ``resetJointState`` per locked joint; the path without locked joints is unchanged. Hold locked joints
inside their URDF limits: PyBullet's limit constraint on a locked joint beyond them would also push the active ones.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from armbench.envs.backends.analytic import check_locked_joints
from armbench.envs.backends.base import Backend, BackendState, check_array, check_dt
from armbench.envs.dynamics.base import ParameterSet
from armbench.envs.dynamics.payload import check_payload_mass, payload_inertia
from armbench.envs.dynamics.urdf_model import (
    PyBulletArm,
    default_urdf_parameters,
    resolve_robot,
    robot_gravity,
    rotor_inertia_from_meta,
)

FRAMES = ("world", "link")
FLOAT64 = np.dtype(np.float64)
#: where the rotor correction takes M_rb and h from (module docstring)
ROTOR_MODELS = ("pybullet", "generated")


def _correction_source(n: int) -> str:
    """Straight-line Python for the rotor-inertia correction of an n-joint arm (see :func:`rotor_correction`)."""
    lines = [
        "def correction(m, h, t, d):",
        f"    {', '.join(f'd{i}' for i in range(n))}, = d",
        f"    {', '.join(f't{i}' for i in range(n))}, = t",
        f"    {', '.join(f'm{i}' for i in range(n))}, = m",
    ]
    for j in range(n):  # Cholesky factor L of A = M + diag(d)
        diag = f"m{j}[{j}] + d{j}" + "".join(f" - l{j}{k} * l{j}{k}" for k in range(j))
        lines += [f"    l{j}{j} = sqrt({diag})", f"    r{j} = 1.0 / l{j}{j}"]
        for i in range(j + 1, n):
            off = f"m{i}[{j}]" + "".join(f" - l{i}{k} * l{j}{k}" for k in range(j))
            lines.append(f"    l{i}{j} = ({off}) * r{j}")
    for i in range(n):  # L y = t − h
        lines.append(f"    y{i} = (t{i} - h[{i}]" + "".join(f" - l{i}{k} * y{k}" for k in range(i)) + f") * r{i}")
    for i in reversed(range(n)):  # Lᵀ x = y
        lines.append(f"    x{i} = (y{i}" + "".join(f" - l{k}{i} * x{k}" for k in range(i + 1, n)) + f") * r{i}")
    lines.append(f"    return [{', '.join(f't{i} - d{i} * x{i}' for i in range(n))}]")
    return "\n".join(lines) + "\n"


def rotor_correction(n: int):
    """``correction(m, h, t, d) -> τ_pb``: solves ``(M + diag(d)) x = t − h`` by Cholesky and returns
    ``t − d ∘ x`` as a list, for M given as PyBullet's nested tuples (n × n), h, t, d sequences of length n.

    For a 6×6 system straight-line Python on floats costs about half of the numpy/LAPACK route (whose time goes
    into converting PyBullet's tuples and calling small ufuncs). Raises ``ValueError`` (math domain error) if
    M + diag(d) is not positive definite.
    """
    namespace: dict[str, Any] = {"sqrt": math.sqrt}
    exec(compile(_correction_source(n), f"<rotor_correction_{n}>", "exec"), namespace)  # noqa: S102
    return namespace["correction"]


def _locked_correction_source(n: int, active: Sequence[int]) -> str:
    """Straight-line Python for the locked-joint correction (see :func:`locked_rotor_correction`)."""
    act = list(active)
    na = len(act)
    lines = ["def correction(m, h, t, d):"]
    if na:
        lines.append(f"    {', '.join(f'd{i}' for i in range(na))}, = d")
    for i, a in enumerate(act):
        lines += [f"    m{i} = m[{a}]", f"    b{i} = t[{a}] - h[{a}]"]
    for j in range(na):  # Cholesky factor L of A = M_AA + diag(d)
        diag = f"m{j}[{act[j]}] + d{j}" + "".join(f" - l{j}_{k} * l{j}_{k}" for k in range(j))
        lines += [f"    l{j}_{j} = sqrt({diag})", f"    r{j} = 1.0 / l{j}_{j}"]
        for i in range(j + 1, na):
            off = f"m{i}[{act[j]}]" + "".join(f" - l{i}_{k} * l{j}_{k}" for k in range(j))
            lines.append(f"    l{i}_{j} = ({off}) * r{j}")
    for i in range(na):  # L y = t_A − h_A
        lines.append(f"    y{i} = (b{i}" + "".join(f" - l{i}_{k} * y{k}" for k in range(i)) + f") * r{i}")
    for i in reversed(range(na)):  # Lᵀ x = y
        lines.append(f"    x{i} = (y{i}" + "".join(f" - l{k}_{i} * x{k}" for k in range(i + 1, na)) + f") * r{i}")
    out = []
    for j in range(n):
        if j in act:
            i = act.index(j)
            out.append(f"t[{j}] - d{i} * x{i}")
        else:
            out.append(f"h[{j}]" + "".join(f" + m[{j}][{a}] * x{i}" for i, a in enumerate(act)))
    lines.append(f"    return [{', '.join(out)}]")
    return "\n".join(lines) + "\n"


def locked_rotor_correction(n: int, active: Sequence[int]):
    """``correction(m, h, t, d) -> τ_pb`` for an n-joint arm whose joints outside ``active`` are locked: solves
    ``(M_AA + diag(d)) x = t_A − h_A`` on the active sub-block by Cholesky (d: the active joints' rotor inertia)
    and returns the full torque list ``τ_pb = M[:, A] x + h`` except on the active rows, where it is written
    ``t_A − d ∘ x`` (the same value, without the rounding of M_AA x + h_A). Given ``τ_pb``, the rigid-body
    acceleration ``M⁻¹(τ_pb − h)`` is ``x`` on the active joints and 0 on the locked ones. M as PyBullet's nested
    tuples (n × n), h, t sequences of length n, d of length len(active). Raises ``ValueError`` (math domain
    error) if M_AA + diag(d) is not positive definite.
    """
    namespace: dict[str, Any] = {"sqrt": math.sqrt}
    name = f"<locked_rotor_correction_{n}_{'_'.join(map(str, active))}>"
    exec(compile(_locked_correction_source(n, active), name, "exec"), namespace)  # noqa: S102
    return namespace["correction"]


def _per_joint(name: str, value: Any, n: int, unit: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    arr = check_array(name, arr, (n,), unit)
    if np.any(arr < 0):
        raise ValueError(f"{name} must be non-negative ({unit}), got {arr.tolist()}")
    return arr


class PyBulletBackend(Backend):
    """One arm simulated by PyBullet with exact rotor inertia (see the module docstring for the plant).

    :param robot: ``"puma560"`` or ``"prob"``.
    :param dt: physics step, s.
    :param rotor_inertia: ``True``: the rotor inertia of ``params`` (default: the robot yaml's); ``False``: none
        (the bare URDF); or a sequence of n values, kg·m².
    :param joint_damping: viscous damping per joint (scalar or n values), N·m·s/rad.
    :param joint_friction: Coulomb friction per joint (scalar or n values), N·m.
    :param friction_velocity: speed scale ``v_s`` of the smooth friction ``F tanh(q̇/v_s)``, rad/s.
    :param gravity: m/s² (along −z); default from the robot yaml or the seed model (9.81 PUMA, 9.8 P-Rob).
    :param urdf_path: use this URDF instead of the packaged one.
    :param params: a parameter set of :class:`armbench.envs.dynamics.urdf_model.UrdfRobotModel`
        (``mass_scale_1..6``, ``rotor_1..6``) for a perturbed plant; default nominal.
    :param payload_mass: a point mass at the ``ee_link`` origin, kg (module docstring, "Payload").
    :param locked_joints: 0-based indices of joints held at their :meth:`reset` position with zero speed; the
        torque given for them is ignored (module docstring, "Locked joints").
    :param rotor_model: ``"pybullet"`` (default: PyBullet's own M_rb and h) or ``"generated"`` (the compiled
        generated URDF model's; faster, not bit-identical; module docstring).
    """

    def __init__(
        self,
        robot: str,
        dt: float = 1e-3,
        rotor_inertia: bool | Sequence[float] = True,
        joint_damping: float | Sequence[float] = 0.0,
        joint_friction: float | Sequence[float] = 0.0,
        friction_velocity: float = 0.01,
        gravity: float | None = None,
        urdf_path: str | Path | None = None,
        params: ParameterSet | None = None,
        payload_mass: float = 0.0,
        locked_joints: Sequence[int] = (),
        rotor_model: str = "pybullet",
    ):
        if not isinstance(rotor_model, str) or rotor_model not in ROTOR_MODELS:
            raise ValueError(f"unknown rotor_model {rotor_model!r}; accepted: {list(ROTOR_MODELS)}")
        self.rotor_model = rotor_model
        self.robot = robot
        self.dt = check_dt(dt)
        urdf, meta = resolve_robot(robot, urdf_path)
        self.urdf_path = urdf
        self.gravity = robot_gravity(robot, meta) if gravity is None else float(gravity)
        n = 6
        nominal = default_urdf_parameters(rotor_inertia_from_meta(meta, n), n)
        if params is None:
            params = nominal
        elif tuple(params.names) != nominal.names:
            raise ValueError(f"params must have the names {list(nominal.names)}, got {list(params.names)}")
        self.params = params
        scale = [params[f"mass_scale_{i}"] for i in range(1, n + 1)]
        if rotor_inertia is True:
            im = np.array([params[f"rotor_{i}"] for i in range(1, n + 1)])
        elif rotor_inertia is False or rotor_inertia is None:
            im = np.zeros(n)
        else:
            im = _per_joint("rotor_inertia", rotor_inertia, n, "kg·m²")
        if np.any(im < 0):
            raise ValueError(f"rotor inertia must be non-negative (kg·m²), got {im.tolist()}")
        self.rotor_inertia = im
        self.joint_damping = _per_joint("joint_damping", joint_damping, n, "N·m·s/rad")
        self.joint_friction = _per_joint("joint_friction", joint_friction, n, "N·m")
        self.friction_velocity = float(friction_velocity)
        if not (math.isfinite(self.friction_velocity) and self.friction_velocity > 0):
            raise ValueError(f"friction_velocity must be a positive number of rad/s, got {friction_velocity!r}")
        self.payload_mass = check_payload_mass(payload_mass)
        self.locked_joints = check_locked_joints(locked_joints, n)

        self._arm = PyBulletArm(urdf, self.gravity, scale)
        a = self._arm
        p, cid, body = a.p, a.client, a.body
        self.n_dof = a.n
        self.link_names = dict(a.link_names)
        self._p, self._cid, self._body, self._joints = p, cid, body, list(a.joints)
        #: the payload's moment of inertia (sphere of radius payload.PAYLOAD_RADIUS), kg·m²
        self.payload_inertia = payload_inertia(self.payload_mass)
        if self.payload_mass > 0:
            self._add_payload()
        p.setTimeStep(self.dt, physicsClientId=cid)
        for link in [-1, *a.all_links]:
            p.changeDynamics(body, link, linearDamping=0.0, angularDamping=0.0, physicsClientId=cid)
        for j in a.joints:
            p.changeDynamics(body, j, jointDamping=0.0, physicsClientId=cid)
        p.setJointMotorControlArray(body, self._joints, p.VELOCITY_CONTROL, forces=[0.0] * n,
                                    physicsClientId=cid)

        self._use_rotor = bool(np.any(im > 0))
        self._im_diag = np.diag(im)
        self._use_damping = bool(np.any(self.joint_damping > 0))
        self._use_friction = bool(np.any(self.joint_friction > 0))
        self._extra_torque = self._use_damping or self._use_friction
        self._zeros = [0.0] * n
        self._shape = (n,)
        self._wrench: np.ndarray | None = None  # pending generalized force of external wrenches, N·m
        self._pending: list[tuple[int, list[float], list[float], list[float]]] = []
        self._locked = bool(self.locked_joints)
        self._correct = rotor_correction(n)
        self._im_tuple = tuple(im.tolist())
        self._active = tuple(i for i in range(n) if i not in self.locked_joints)
        self._correct_locked = locked_rotor_correction(n, self._active)
        self._im_active = tuple(float(im[i]) for i in self._active)
        self._lock_targets: list[tuple[int, float]] = []  # (PyBullet joint index, held position, rad)
        # generalized force of external wrenches needed by the torque correction (rotor inertia or locks)
        self._track_wrench = self._use_rotor or self._locked
        self._torque_mode = p.TORQUE_CONTROL
        infos = [p.getJointInfo(body, j, physicsClientId=cid) for j in a.all_links]
        self._parent = {row[0]: row[16] for row in infos}
        self._dof_of = {j: k for k, j in enumerate(a.joints)}
        self._axis_com = {row[0]: np.asarray(row[13], dtype=np.float64) for row in infos}  # in the COM frame
        self._fd = self._generated_dynamics(robot, urdf_path, params, im) if rotor_model == "generated" else None
        #: where the torque correction takes M_rb and h from: "generated", "pybullet", or "none" (no rotor inertia
        #: and no locked joints: no correction)
        self.correction_source = "generated" if self._fd is not None else "pybullet" if self._track_wrench else "none"
        self.reset(np.zeros(n))

    def _generated_dynamics(self, robot: str, urdf_path: Any, params: ParameterSet, im: np.ndarray):
        """The generated model's forward dynamics ``fd(q, qd, tau) -> q̈`` of this plant (compiled), or ``None``
        where that model does not describe it (payload, another URDF or gravity, locked joints)."""
        if not self._use_rotor or self.payload_mass > 0 or urdf_path is not None or self._locked:
            return None
        from armbench.envs.dynamics.urdf_generated import GeneratedUrdfModel

        n = self.n_dof
        model = GeneratedUrdfModel(robot, params.replace(**{f"rotor_{i + 1}": float(im[i]) for i in range(n)}))
        if model.g != self.gravity:
            return None
        return model.forward_dynamics

    def _add_payload(self) -> None:
        """Add :attr:`payload_mass` at the ``ee_link`` origin with one ``changeDynamics`` call (mass and inertia
        together: ``mass=`` alone would reset the link's inertia), before any dynamics query (PyBullet caches the
        inertial data at the first mass-matrix / inverse-dynamics query)."""
        p, cid, body = self._p, self._cid, self._body
        if "ee_link" not in self.link_names:
            raise ValueError(f"{self.urdf_path}: no link 'ee_link' to carry the payload; links: "
                             f"{list(self.link_names)}")
        ee = self.link_names["ee_link"]
        mass, _, inertia, com, *_ = p.getDynamicsInfo(body, ee, physicsClientId=cid)
        if max(abs(x) for x in com) > 1e-12:
            raise ValueError(f"{self.urdf_path}: ee_link's centre of mass {com} is not at its origin; a payload at "
                             f"the origin would need a moved inertial frame, which PyBullet cannot change")
        p.changeDynamics(body, ee, mass=mass + self.payload_mass,
                         localInertiaDiagonal=[x + self.payload_inertia for x in inertia], physicsClientId=cid)

    # -- lifecycle -------------------------------------------------------------------------------------------
    def close(self) -> None:
        """Disconnect the PyBullet client."""
        arm = getattr(self, "_arm", None)
        if arm is not None:
            arm.close()

    def __del__(self):
        self.close()

    @property
    def client(self) -> int:
        """The PyBullet physics client id of this backend."""
        return self._cid

    @property
    def body(self) -> int:
        """The PyBullet body id of the arm."""
        return self._body

    # -- state -----------------------------------------------------------------------------------------------
    def _write_state(self, q: np.ndarray, qd: np.ndarray) -> None:
        p, cid, body = self._p, self._cid, self._body
        if self._locked:
            qd = qd.copy()
            qd[list(self.locked_joints)] = 0.0
            self._lock_targets = [(self._joints[i], float(q[i])) for i in self.locked_joints]
        for j, qi, qdi in zip(self._joints, q.tolist(), qd.tolist(), strict=True):
            p.resetJointState(body, j, qi, qdi, physicsClientId=cid)
        self._read_state()
        self._pending = []
        self._wrench = None

    def _read_state(self) -> None:
        self._q, self._qd, _, _ = zip(
            *self._p.getJointStates(self._body, self._joints, physicsClientId=self._cid), strict=True
        )

    def reset(self, q: Any, qd: Any = None) -> None:
        """Joint positions ``q`` (rad, shape (n,)) and speeds ``qd`` (rad/s, default 0); time restarts at 0.
        Locked joints are held at their ``q`` from here on, and their ``qd`` is set to 0."""
        n = self.n_dof
        q = check_array("q", q, (n,), "rad")
        qd = np.zeros(n) if qd is None else check_array("qd", qd, (n,), "rad/s")
        self._write_state(q, qd)
        self._steps = 0

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of q (rad) and q̇ (rad/s), shape (n,)."""
        return np.array(self._q), np.array(self._qd)

    def get_state(self) -> BackendState:
        """Joint positions, speeds and the step count (external wrenches pending for the next step are not
        part of the snapshot)."""
        return BackendState(tuple(self._q), tuple(self._qd), self._steps, "pybullet")

    def set_state(self, s: BackendState) -> None:
        s = self._check_snapshot(s)
        if s.extra != "pybullet" or len(s.q) != self.n_dof:
            raise ValueError("set_state expects a snapshot taken by PyBulletBackend.get_state() of the same arm")
        self._write_state(np.array(s.q), np.array(s.qd))
        self._steps = int(s.steps)

    # -- external wrench -------------------------------------------------------------------------------------
    def _link_index(self, link: int | str) -> int:
        if isinstance(link, str):
            if link not in self.link_names:
                raise ValueError(f"unknown link {link!r}; accepted: {list(self.link_names)}")
            return self.link_names[link]
        if isinstance(link, (int, np.integer)) and int(link) in self.link_names.values():
            return int(link)
        raise ValueError(
            f"link must be a link name or PyBullet link index; accepted: {self.link_names}, got {link!r}"
        )

    def apply_external_wrench(
        self, link: int | str, force: Any = (0.0, 0.0, 0.0), torque: Any = (0.0, 0.0, 0.0), frame: str = "world"
    ) -> None:
        """Apply a force (N) at the centre of mass of ``link`` and a torque (N·m) on it during the next step.

        :param link: a link name (``"link1"`` … ``"link6"``, ``"ee_link"``) or its PyBullet index.
        :param frame: ``"world"``: vectors in world axes; ``"link"``: in the axes of the link's URDF frame.
        Wrenches accumulate until the next :meth:`step`, which applies and then clears them.
        """
        if frame not in FRAMES:
            raise ValueError(f"frame must be one of {list(FRAMES)}, got {frame!r}")
        idx = self._link_index(link)
        f = check_array("force", force, (3,), "N")
        t = check_array("torque", torque, (3,), "N·m")
        p, cid, body = self._p, self._cid, self._body
        ls = p.getLinkState(body, idx, computeForwardKinematics=1, physicsClientId=cid)
        # ls[0], ls[1]: world pose of the link's inertial (COM) frame; ls[2], ls[3]: that frame in the URDF link
        # frame (exact URDF values). The URDF link frame's own world pose (ls[4], ls[5]) comes back in single
        # precision, so it is rebuilt from these.
        r_com = np.array(p.getMatrixFromQuaternion(ls[1])).reshape(3, 3)
        r_inertial = np.array(p.getMatrixFromQuaternion(ls[3])).reshape(3, 3)
        com = list(ls[0])
        if frame == "link":
            r_link = r_com @ r_inertial.T
            f, t = r_link @ f, r_link @ t
        self._pending.append((idx, com, f.tolist(), t.tolist()))
        if self._track_wrench:
            gen = self._generalized_force(idx, np.asarray(com), f, t)
            self._wrench = gen if self._wrench is None else self._wrench + gen

    # -- stepping --------------------------------------------------------------------------------------------
    def _generalized_force(self, idx: int, point: np.ndarray, force: np.ndarray, torque: np.ndarray) -> np.ndarray:
        """Joint torques equivalent to ``force`` (N) at the world ``point`` and ``torque`` (N·m) on link ``idx``:
        τ_j = a_j · ((point − o_j) × force + torque) for each revolute joint j between the base and the link, with
        the joint axis a_j and a point o_j on it from the double-precision COM-frame poses of the links (the
        Jacobian of ``p.calculateJacobian`` is not used: its point convention depends on the joint frames)."""
        p, cid, body = self._p, self._cid, self._body
        chain_links = []
        j = idx
        while j >= 0:
            chain_links.append(j)
            j = self._parent[j]
        states = p.getLinkStates(body, chain_links, computeForwardKinematics=1, physicsClientId=cid)
        out = np.zeros(self.n_dof)
        for j, ls in zip(chain_links, states, strict=True):
            if j not in self._dof_of:
                continue
            r_com = np.array(p.getMatrixFromQuaternion(ls[1])).reshape(3, 3)
            r_inertial = np.array(p.getMatrixFromQuaternion(ls[3])).reshape(3, 3)
            origin = np.asarray(ls[0]) - r_com @ (r_inertial.T @ np.asarray(ls[2]))  # the joint's frame origin
            axis = r_com @ self._axis_com[j]
            out[self._dof_of[j]] = axis @ (np.cross(point - origin, force) + torque)
        return out

    def joint_torque_terms(self, qd: np.ndarray) -> np.ndarray:
        """Damping and friction torque −D q̇ − F tanh(q̇/v_s) at joint speeds ``qd``, N·m."""
        out = np.zeros(self.n_dof)
        if self._use_damping:
            out -= self.joint_damping * qd
        if self._use_friction:
            out -= self.joint_friction * np.tanh(qd / self.friction_velocity)
        return out

    def step(self, tau: Any) -> None:
        """One physics step of :attr:`dt` with joint torque ``tau`` (N·m, shape (n,)) held."""
        if type(tau) is np.ndarray and tau.dtype is FLOAT64 and tau.shape == self._shape:
            t = tau
        else:
            t = check_array("tau", tau, self._shape, "N·m")
        if self._locked:
            self._step_locked(t, tau)
            return
        p, cid, body = self._p, self._cid, self._body
        if self._extra_torque:
            t = t + self.joint_torque_terms(np.array(self._qd))
        if self._fd is not None:
            tw = t if self._wrench is None else t + self._wrench
            forces = (t - self.rotor_inertia * self._fd(np.array(self._q), np.array(self._qd), tw)).tolist()
        elif self._use_rotor:
            # (M_rb + diag(Im)) q̈* = τ' − h; τ_pb = τ' − diag(Im) q̈*. Positional arguments (flags = 0, client id) parse
            # faster than keywords (pybullet is pinned, and the tests check the result on clients other than 0). A
            # compiled correction is no faster: handing it PyBullet's nested tuples costs what the arithmetic does.
            q = self._q
            h = p.calculateInverseDynamics(body, q, self._qd, self._zeros, 0, cid)
            if self._wrench is not None:
                h = [hi - wi for hi, wi in zip(h, self._wrench.tolist(), strict=True)]
            try:
                forces = self._correct(p.calculateMassMatrix(body, q, 0, cid), h, t.tolist(), self._im_tuple)
            except ValueError:
                raise RuntimeError(f"M_rb + diag(Im) is not positive definite at q = {list(q)}") from None
        else:
            forces = t.tolist()
        self._advance(forces, t, tau)

    def step_state(self, tau: Any) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`step`, then :meth:`state`: the new q (rad) and q̇ (rad/s), fresh arrays of shape (n,)."""
        self.step(tau)
        return np.array(self._q), np.array(self._qd)

    def _advance(self, forces: list[float], t: np.ndarray, tau: Any) -> None:
        """Apply the joint forces (and pending wrenches), step PyBullet once, re-set locked joints, read the state."""
        p, cid, body = self._p, self._cid, self._body
        if not math.isfinite(sum(forces)):
            check_array("tau", tau, self._shape, "N·m")
            raise ValueError(f"the joint torque became non-finite (tau = {t.tolist()}, q = {list(self._q)}, "
                             f"qd = {list(self._qd)}); accepted: finite torques of moderate size")
        if self._pending:
            for idx, com, f, tq in self._pending:
                p.applyExternalForce(body, idx, f, com, p.WORLD_FRAME, physicsClientId=cid)
                p.applyExternalTorque(body, idx, tq, p.WORLD_FRAME, physicsClientId=cid)
            self._pending = []
            self._wrench = None
        p.setJointMotorControlArray(body, self._joints, self._torque_mode, forces=forces, physicsClientId=cid)
        p.stepSimulation(cid)
        for j, v in self._lock_targets:
            p.resetJointState(body, j, v, 0.0, cid)
        self._q, self._qd, _, _ = zip(*p.getJointStates(body, self._joints, cid), strict=True)
        self._steps += 1

    def _step_locked(self, t: np.ndarray, tau: Any) -> None:
        """:meth:`step` with locked joints: τ_pb = M_rb [q̈*_A; 0] + h (module docstring, "Locked joints"), then
        the locked joints are put back exactly at their held position with zero speed."""
        p, cid, body = self._p, self._cid, self._body
        if self._extra_torque:
            t = t + self.joint_torque_terms(np.array(self._qd))
        q = self._q
        h = p.calculateInverseDynamics(body, q, self._qd, self._zeros, 0, cid)
        if self._wrench is not None:
            h = [hi - wi for hi, wi in zip(h, self._wrench.tolist(), strict=True)]
        try:
            forces = self._correct_locked(p.calculateMassMatrix(body, q, 0, cid), h, t.tolist(), self._im_active)
        except ValueError:
            raise RuntimeError(f"M_AA + diag(Im_A) is not positive definite at q = {list(q)}") from None
        self._advance(forces, t, tau)

    def acceleration(self, tau: Any) -> np.ndarray:
        """The joint acceleration (rad/s²) the plant would have with ``tau`` in the current state (no wrench):
        ``(M_rb + diag(Im))⁻¹ (τ' − h)``, computed with PyBullet's own M_rb and h; with locked joints the reduced
        ``(M_AA + diag(Im_A))⁻¹ (τ'_A − h_A)`` on the active joints and 0 on the locked ones."""
        t = check_array("tau", tau, self._shape, "N·m") + self.joint_torque_terms(np.array(self._qd))
        p, cid, body = self._p, self._cid, self._body
        m = np.array(p.calculateMassMatrix(body, self._q, physicsClientId=cid)) + self._im_diag
        h = np.array(p.calculateInverseDynamics(body, self._q, self._qd, self._zeros, physicsClientId=cid))
        if not self._locked:
            return np.linalg.solve(m, t - h)
        act = list(self._active)
        out = np.zeros(self.n_dof)
        if act:
            out[act] = np.linalg.solve(m[np.ix_(act, act)], (t - h)[act])
        return out
