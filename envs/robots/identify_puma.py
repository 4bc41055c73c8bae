"""Identify the PUMA 560 URDF's inertial parameters from the seed closed-form model, and write the URDF.

    python -m armbench.envs.robots.identify_puma [--samples 400] [--seed 0] [--no-write]

What it does
------------
1. A small vectorised rigid-body routine for a standard-D-H serial chain (:func:`mass_matrix`,
   :func:`gravity`, :func:`regressor`): M(q) from the kinetic energy of every link through its Jacobians,
   G(q) as the gradient of the potential energy. Both are linear in the 10 standard inertial parameters of
   each link (mass m, first moment h = m·c and the inertia tensor about the link-frame origin), which
   :func:`regressor` exposes. It is the project's own code for the identification and a second
   implementation against which the tests check PyBullet.
2. A least-squares fit (``scipy.optimize.least_squares``) of the 6 links' inertial parameters so that
   M_rb(q) + diag(Im) and G(q) match the seed model (:mod:`armbench.envs.dynamics.puma560_seed`) on random
   configurations with q4 = q5 = q6 = 0 (where the printed model holds) within the seed's joint limits.
   Every link is parametrised by the Cholesky factor L of its 4×4 pseudo-inertia J = L·Lᵀ, so every iterate
   is a physically consistent rigid body (m > 0, inertia about the COM positive semi-definite, triangle
   inequality). The start is the Corke & Armstrong-Helouvry consensus set mapped into this D-H convention
   (see :func:`consensus_links`), which also serves as a weak regulariser for what the seed model does not
   observe; the wrist masses m4…m6 stay at the consensus values (the seed constants only see m3+m4+m5+m6).
3. Writes ``puma560.urdf`` and ``puma560.yaml`` next to this file (atomically: temp file, then
   ``os.replace``), and prints the fitted parameters, the fit figures, the AKB constants the fitted rigid
   body implies and the rigid-body identities the seed's constants miss.

Conventions (those of the seed model): seed 000 Table 2 read as *standard* D-H,
T_i = Rz(θi)·Tz(di)·Tx(ai)·Rx(αi), z0 up, gravity −z, g = 9.81 m/s². Link i's parameters are given in D-H
frame i (the frame at the distal end of link i). URDF link i's frame is the D-H frame i−1 rotated by θi (the
joint frame), so the URDF joint i+1 origin is the fixed part Tz(di)·Tx(ai)·Rx(αi) of T_i, every joint axis is
the local z axis and θ = 0 is the D-H zero: joint angles mean exactly the same in the URDF and in the seed
model. Units: m, kg, kg·m², N·m, rad.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import time
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from armbench.core.files import write_text_atomically
from scipy.optimize import least_squares

if TYPE_CHECKING:
    from armbench.envs.dynamics.base import JointLimits

# --- kinematics: seed 000 Table 2 read as standard D-H (m, rad) ---------------------------------------------
DH_ALPHA = np.array([-np.pi / 2, 0.0, np.pi / 2, -np.pi / 2, np.pi / 2, 0.0])
DH_A = np.array([0.0, 0.4318, 0.0203, 0.0, 0.0, 0.0])
DH_D = np.array([0.0, 0.14909, 0.0, 0.43307, 0.0, 0.05625])
N_DOF = 6
#: m/s²; the value the AKB gravity constants are consistent with (see the module notes in the YAML)
GRAVITY = 9.81
GRAVITY_VECTOR = np.array([0.0, 0.0, -GRAVITY])

ROBOTS_DIR = Path(__file__).resolve().parent
URDF_PATH = ROBOTS_DIR / "puma560.urdf"
YAML_PATH = ROBOTS_DIR / "puma560.yaml"

#: order of the 10 standard inertial parameters of one link (the regressor's columns):
#: m [kg]; h = m·c [kg·m] in the link frame; inertia about the link-frame origin [kg·m²], tensor entries
#: (ixy is the tensor element I[0, 1] = −∫x·y dm, as in URDF)
PARAM_NAMES = ("m", "hx", "hy", "hz", "ixx", "iyy", "izz", "ixy", "ixz", "iyz")


# --- link inertial parameters -------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class LinkInertia:
    """Inertial parameters of one rigid link, in its D-H link frame.

    :param mass: kg.
    :param com: centre of mass (3,), m, in the link frame.
    :param inertia: inertia tensor about the COM (3, 3), kg·m², axes of the link frame.
    """

    mass: float
    com: np.ndarray
    inertia: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "com", np.asarray(self.com, dtype=np.float64).reshape(3))
        inertia = np.asarray(self.inertia, dtype=np.float64).reshape(3, 3)
        object.__setattr__(self, "inertia", 0.5 * (inertia + inertia.T))

    def standard_parameters(self) -> np.ndarray:
        """The 10 standard parameters (see :data:`PARAM_NAMES`): m, m·c, inertia about the frame origin."""
        m, c = self.mass, self.com
        io = self.inertia + m * (c @ c * np.eye(3) - np.outer(c, c))
        return np.array([m, *(m * c), io[0, 0], io[1, 1], io[2, 2], io[0, 1], io[0, 2], io[1, 2]])

    @classmethod
    def from_standard_parameters(cls, pi: np.ndarray) -> LinkInertia:
        """Inverse of :meth:`standard_parameters` (needs m > 0)."""
        m = float(pi[0])
        c = np.asarray(pi[1:4]) / m
        io = np.array([[pi[4], pi[7], pi[8]], [pi[7], pi[5], pi[9]], [pi[8], pi[9], pi[6]]])
        return cls(m, c, io - m * (c @ c * np.eye(3) - np.outer(c, c)))

    def principal_moments(self) -> np.ndarray:
        """Eigenvalues of the inertia about the COM, ascending, kg·m²."""
        return np.linalg.eigvalsh(self.inertia)

    def is_physically_consistent(self, tol: float = 1e-12) -> bool:
        """m > 0, inertia about the COM positive semi-definite and satisfying the triangle inequality."""
        e = self.principal_moments()
        return bool(self.mass > 0 and e[0] >= -tol and e[0] + e[1] >= e[2] - tol)

    def transformed(self, T: np.ndarray) -> LinkInertia:
        """The same body expressed in a frame F' where ``T`` (4×4) maps link-frame coordinates into F'."""
        R, p = T[:3, :3], T[:3, 3]
        return LinkInertia(self.mass, R @ self.com + p, R @ self.inertia @ R.T)


def links_to_array(links: Sequence[LinkInertia]) -> np.ndarray:
    """Stack the links' standard parameters into shape (n, 10)."""
    return np.stack([link.standard_parameters() for link in links])


# --- D-H kinematics -----------------------------------------------------------------------------------------
def dh_fixed_transform(i: int) -> np.ndarray:
    """The constant part Tz(d_i)·Tx(a_i)·Rx(α_i) of the D-H transform of joint ``i`` (0-based), 4×4."""
    ca, sa = math.cos(DH_ALPHA[i]), math.sin(DH_ALPHA[i])
    return np.array(
        [[1.0, 0.0, 0.0, DH_A[i]], [0.0, ca, -sa, 0.0], [0.0, sa, ca, DH_D[i]], [0.0, 0.0, 0.0, 1.0]]
    )


def dh_frames(q: np.ndarray) -> np.ndarray:
    """World poses of the D-H frames 0…n, shape (..., n+1, 4, 4); frame 0 is the base (z up)."""
    q = np.asarray(q, dtype=np.float64)
    batch = q.shape[:-1]
    frames = np.empty((*batch, N_DOF + 1, 4, 4))
    frames[..., 0, :, :] = np.eye(4)
    for i in range(N_DOF):
        c, s = np.cos(q[..., i]), np.sin(q[..., i])
        rz = np.zeros((*batch, 4, 4))
        rz[..., 0, 0], rz[..., 0, 1], rz[..., 1, 0], rz[..., 1, 1] = c, -s, s, c
        rz[..., 2, 2] = rz[..., 3, 3] = 1.0
        frames[..., i + 1, :, :] = frames[..., i, :, :] @ rz @ dh_fixed_transform(i)
    return frames


def dh_fk(q: np.ndarray) -> np.ndarray:
    """World pose (..., 4, 4) of the flange (D-H frame 6)."""
    return dh_frames(q)[..., -1, :, :]


def _skew(v: np.ndarray) -> np.ndarray:
    """[v]× for v of shape (..., 3), shape (..., 3, 3)."""
    z = np.zeros(v.shape[:-1])
    return np.stack(
        [
            np.stack([z, -v[..., 2], v[..., 1]], -1),
            np.stack([v[..., 2], z, -v[..., 0]], -1),
            np.stack([-v[..., 1], v[..., 0], z], -1),
        ],
        -2,
    )


def link_jacobians(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Geometric Jacobians of the link-frame origins.

    :returns: ``Jv`` (..., n, 3, n) linear velocity of the origin of frame i [m/rad], ``Jw`` (..., n, 3, n)
        angular velocity of link i [1], both in world coordinates; ``R`` (..., n, 3, 3) and ``p`` (..., n, 3)
        the frames' world orientations and origins.
    """
    F = dh_frames(q)
    z = F[..., :-1, :3, 2]  # joint j axis = z of frame j-1, (..., n, 3)
    o = F[..., :-1, :3, 3]  # a point on it
    R, p = F[..., 1:, :3, :3], F[..., 1:, :3, 3]
    mask = np.tril(np.ones((N_DOF, N_DOF)))  # link i moves with joints j <= i
    Jw = np.einsum("ij,...jk->...ikj", mask, z)
    Jv = np.einsum(
        "ij,...ijk->...ikj", mask, np.cross(z[..., None, :, :], p[..., :, None, :] - o[..., None, :, :])
    )
    return Jv, Jw, R, p


def regressor(q: np.ndarray, g: np.ndarray = GRAVITY_VECTOR) -> tuple[np.ndarray, np.ndarray]:
    """Linear maps from the standard parameters π (n·10, ordered link by link as :data:`PARAM_NAMES`) to M, G.

    Kinetic energy of link i with origin velocity v = Jv q̇ and angular velocity ω = Jw q̇ (body-frame versions
    V = Rᵀ Jv, W = Rᵀ Jw): T_i = ½ m |v|² + vᵀ (ω × R h) + ½ ωᵀ R Ī Rᵀ ω, so
    M_i = m VᵀV − Vᵀ[h]×W + Wᵀ[h]×V + Wᵀ Ī W. Potential V = −gᵀ Σ_i (m_i p_i + R_i h_i), and
    ∂(p_i, R_i h_i)/∂q_j = z_j × (·) for j ≤ i, so G = ∂V/∂q.

    :param q: joint angles (..., n), rad.
    :param g: gravity vector (3,), m/s².
    :returns: ``YM`` (..., n, n, n·10) with M = YM @ π [kg·m²], ``YG`` (..., n, n·10) with G = YG @ π [N·m].
    """
    Jv, Jw, R, p = link_jacobians(q)
    V = np.einsum("...iab,...iak->...ibk", R, Jv)  # body-frame linear Jacobian (..., n, 3, n)
    W = np.einsum("...iab,...iak->...ibk", R, Jw)
    batch = np.shape(q)[:-1]
    YM = np.zeros((*batch, N_DOF, N_DOF, N_DOF, 10))
    eye = np.eye(3)
    YM[..., 0] = np.einsum("...iaj,...iak->...jki", V, V)
    for a in range(3):
        S = _skew(eye[a])
        t = np.einsum("...ibj,bc,...ick->...jki", V, S, W)
        YM[..., 1 + a] = -t - np.swapaxes(t, -3, -2)  # −Vᵀ[h]×W + Wᵀ[h]×V, symmetric
    for col, (a, b) in zip(range(4, 10), ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)), strict=True):
        t = np.einsum("...ij,...ik->...jki", W[..., :, a, :], W[..., :, b, :])
        YM[..., col] = t if a == b else t + np.swapaxes(t, -3, -2)
    # gravity: joint j, link i >= j
    F = dh_frames(q)
    z, o = F[..., :-1, :3, 2], F[..., :-1, :3, 3]
    mask = np.tril(np.ones((N_DOF, N_DOF)))  # [i, j]
    YG = np.zeros((*batch, N_DOF, N_DOF, 10))
    lever = p[..., :, None, :] - o[..., None, :, :]  # (..., i, j, 3)
    YG[..., 0] = -np.einsum("ij,...ija,a->...ji", mask, np.cross(z[..., None, :, :], lever), g)
    for a in range(3):
        Rh = R[..., :, :, a]  # (..., i, 3): world direction of the link's axis a
        YG[..., 1 + a] = -np.einsum(
            "ij,...ija,a->...ji", mask, np.cross(z[..., None, :, :], Rh[..., :, None, :]), g
        )
    return YM.reshape(*batch, N_DOF, N_DOF, N_DOF * 10), YG.reshape(*batch, N_DOF, N_DOF * 10)


def mass_matrix(q: np.ndarray, links: Sequence[LinkInertia] | np.ndarray) -> np.ndarray:
    """Rigid-body joint-space inertia M_rb(q) (..., n, n), kg·m² (no rotor inertia)."""
    pi = _as_params(links)
    return regressor(q)[0] @ pi


def gravity(
    q: np.ndarray, links: Sequence[LinkInertia] | np.ndarray, g: np.ndarray = GRAVITY_VECTOR
) -> np.ndarray:
    """Gravity torques G(q) = ∂V/∂q (..., n), N·m."""
    pi = _as_params(links)
    return regressor(q, g)[1] @ pi


def _as_params(links: Sequence[LinkInertia] | np.ndarray) -> np.ndarray:
    if isinstance(links, np.ndarray):
        return links.reshape(-1)
    return links_to_array(links).reshape(-1)


# --- the consensus set, mapped into this convention ---------------------------------------------------------
#: Corke & Armstrong-Helouvry (ICRA 1994) consensus set: mass [kg], COM in its link frame [m], principal
#: moments about the COM along its link-frame axes [kg·m²]; its own standard D-H below. Link 1's mass is not
#: in the set (it is unobservable for a fixed-base arm); see LINK1_PLACEHOLDER_MASS.
CONSENSUS_MASS = (0.0, 17.4, 4.8, 0.82, 0.34, 0.09)
CONSENSUS_COM = (
    (0, 0, 0),
    (-0.3638, 0.006, 0.2275),
    (-0.0203, -0.0141, 0.070),
    (0, 0.019, 0),
    (0, 0, 0),
    (0, 0, 0.032),
)
CONSENSUS_INERTIA = (
    (0, 0.35, 0),
    (0.13, 0.524, 0.539),
    (0.066, 0.086, 0.0125),
    (1.8e-3, 1.3e-3, 1.8e-3),
    (0.3e-3, 0.4e-3, 0.3e-3),
    (0.15e-3, 0.15e-3, 0.04e-3),
)
CONSENSUS_ALPHA = (np.pi / 2, 0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, 0.0)
CONSENSUS_A = (0.0, 0.4318, 0.0203, 0.0, 0.0, 0.0)
CONSENSUS_D = (0.672, 0.0, 0.15005, 0.4318, 0.0, 0.0)
#: kg; a placeholder for the turret: with a fixed base only its inertia about the joint-1 axis is observable
LINK1_PLACEHOLDER_MASS = 10.0


def _std_dh(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """Standard D-H transform Rz(θ)·Tz(d)·Tx(a)·Rx(α), 4×4 (m, rad)."""
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array(
        [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d], [0, 0, 0, 1]]
    )


def consensus_links() -> list[LinkInertia]:
    """The consensus set expressed in this D-H convention's link frames.

    Both conventions have the same zero pose shape (upper arm horizontal along +x0, forearm up), but the
    consensus D-H puts the shoulder offset on the −y0 side (α1 = +π/2, d3 along z2 = −y0) where this one puts
    it on +y0 (α1 = −π/2, d2 along z1 = +y0): at q = 0 one arm is the mirror image of the other in the x0–z0
    plane. So each consensus link body at q = 0 is placed in the world (base shifted down by its d1 = 0.672 m
    so that the shoulders coincide), mirrored y → −y, and expressed in this convention's link frame at q = 0.
    The link lengths differ by ~1 mm (d2 0.14909 vs 0.15005, d4 0.43307 vs 0.4318), which moves the COMs by as
    much. The two tables do not settle which of the mirror images the real arm is (nor can a reading with
    joint zeros shifted by π be excluded), so the result serves only as the fit's start and regulariser.
    Link 1 gets :data:`LINK1_PLACEHOLDER_MASS` as a solid cylinder about the joint-1 axis with the consensus
    I_yy = 0.35 kg·m² (the set gives it no mass).
    """
    mirror = np.diag([1.0, -1.0, 1.0])
    shift = np.array([0.0, 0.0, -CONSENSUS_D[0]])
    T_cons = np.eye(4)
    ours = dh_frames(np.zeros(N_DOF))
    links = []
    for i in range(N_DOF):
        T_cons = T_cons @ _std_dh(0.0, CONSENSUS_D[i], CONSENSUS_A[i], CONSENSUS_ALPHA[i])
        m = CONSENSUS_MASS[i]
        inertia = np.diag(CONSENSUS_INERTIA[i]).astype(float)
        com = np.array(CONSENSUS_COM[i], dtype=float)
        if i == 0:  # consensus link 1: I_yy about y1 = z0 (the joint-1 axis), no mass given
            m = LINK1_PLACEHOLDER_MASS
            izz_axis = CONSENSUS_INERTIA[0][1]
            r2 = 2 * izz_axis / m  # solid cylinder of radius r about its axis: I = m r²/2; height 2r
            i_perp = m * (3 * r2 + (2 * math.sqrt(r2)) ** 2) / 12
            inertia = np.diag([i_perp, izz_axis, i_perp])
        world_com = mirror @ (T_cons[:3, :3] @ com + T_cons[:3, 3] + shift)
        world_inertia = mirror @ T_cons[:3, :3] @ inertia @ T_cons[:3, :3].T @ mirror
        R, p = ours[i + 1, :3, :3], ours[i + 1, :3, 3]
        links.append(project_to_consistent(LinkInertia(m, R.T @ (world_com - p), R.T @ world_inertia @ R)))
    return links


def project_to_consistent(link: LinkInertia, rel_floor: float = 1e-3) -> LinkInertia:
    """The nearest physically consistent body with the same mass and COM: the second moments about the COM
    (eigenvalues of Σ_c = ½·tr(I)·1 − I, which are ≥ 0 exactly when the triangle inequality holds) are clipped
    at ``rel_floor`` × their trace. The consensus link 3 needs it: its principal moments
    (0.066, 0.086, 0.0125) violate the triangle inequality (0.066 + 0.0125 < 0.086); the projection gives
    ≈ (0.0698, 0.086, 0.0164)."""
    sigma = 0.5 * np.trace(link.inertia) * np.eye(3) - link.inertia
    w, U = np.linalg.eigh(sigma)
    w = np.maximum(w, rel_floor * max(w.sum(), 1e-12))
    sigma = U @ np.diag(w) @ U.T
    return LinkInertia(link.mass, link.com, np.trace(sigma) * np.eye(3) - sigma)


# --- physically consistent parametrisation ------------------------------------------------------------------
_TRIL = np.tril_indices(4)


def pseudo_inertia(link: LinkInertia) -> np.ndarray:
    """4×4 pseudo-inertia [[m, hᵀ], [h, Σ]] about the link origin (Σ = ∫ r rᵀ dm), kg, kg·m, kg·m²."""
    pi = link.standard_parameters()
    m, h = pi[0], pi[1:4]
    i_origin = np.array([[pi[4], pi[7], pi[8]], [pi[7], pi[5], pi[9]], [pi[8], pi[9], pi[6]]])
    sigma = 0.5 * np.trace(i_origin) * np.eye(3) - i_origin
    J = np.empty((4, 4))
    J[0, 0], J[0, 1:], J[1:, 0], J[1:, 1:] = m, h, h, sigma
    return J


def _cholesky_of(link: LinkInertia) -> np.ndarray:
    """Lower-triangular L with L·Lᵀ = pseudo-inertia (10 entries, row-major lower triangle)."""
    J = pseudo_inertia(link)
    L = np.linalg.cholesky(J + 1e-15 * np.trace(J) * np.eye(4))
    return L[_TRIL]


def _pi_from_cholesky(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Standard parameters π (10,) of J = L·Lᵀ and dπ/dθ (10, 10), θ the lower triangle of L."""
    L = np.zeros((4, 4))
    L[_TRIL] = theta
    J = L @ L.T
    dJ = np.zeros((10, 4, 4))
    for k, (r, c) in enumerate(zip(*_TRIL, strict=True)):
        E = np.zeros((4, 4))
        E[r, c] = 1.0
        dJ[k] = E @ L.T + L @ E.T

    def to_pi(Jm: np.ndarray) -> np.ndarray:
        sigma = Jm[..., 1:, 1:]
        i_origin = np.trace(sigma, axis1=-2, axis2=-1)[..., None, None] * np.eye(3) - sigma
        return np.stack(
            [
                Jm[..., 0, 0],
                Jm[..., 1, 0],
                Jm[..., 2, 0],
                Jm[..., 3, 0],
                i_origin[..., 0, 0],
                i_origin[..., 1, 1],
                i_origin[..., 2, 2],
                i_origin[..., 0, 1],
                i_origin[..., 0, 2],
                i_origin[..., 1, 2],
            ],
            -1,
        )

    return to_pi(J), to_pi(dJ).T


def _link_from_cholesky(theta: np.ndarray) -> LinkInertia:
    return LinkInertia.from_standard_parameters(_pi_from_cholesky(theta)[0])


# --- the fit ------------------------------------------------------------------------------------------------
@dataclasses.dataclass
class FitResult:
    """Output of :func:`identify`."""

    links: list[LinkInertia]
    initial: list[LinkInertia]
    rotor_inertia: np.ndarray
    q_fit: np.ndarray
    #: ½ Σ r² at the solution, and its part that no parameter values can remove (the data residual
    #: orthogonal to the regressor's range: the printed model's entries no rigid body has, e.g. A25 = 0)
    cost: float
    irreducible_cost: float
    nfev: int
    message: str
    seconds: float


def sample_fit_configurations(rng: np.random.Generator, n: int) -> np.ndarray:
    """Random configurations within the seed's joint limits with q4 = q5 = q6 = 0 (rad), shape (n, 6)."""
    from armbench.envs.dynamics import load_model

    q = load_model("puma560").limits.sample_positions(rng, n)
    q[:, 3:] = 0.0
    return q


def identify(
    n_samples: int = 400,
    seed: int = 0,
    reg_weight: float = 1e-3,
    g_weight: float = 1.0,
    plant_weight: float = 1.0,
    verbose: int = 0,
) -> FitResult:
    """Fit the links' inertial parameters to the seed model.

    Residuals per configuration q (each block divided by √B, so the cost is a mean over configurations):

    - rigid-body M: D^(-1/2)·(M_rb(q) − (M_seed(q) − diag(Im)))·D^(-1/2) with D = diag(M_seed(q) − diag(Im)),
      the 21 upper-triangle entries (off-diagonal ones ×√2: the block is the Frobenius norm of the scaled
      error). Relative to the rigid part, so that the small wrist constants (I14, I17, I23: 1e-3…4e-5 kg·m²,
      against rotor inertias of ~0.2 kg·m²) are fitted as constants and not lost in the rotor inertia.
    - plant M (weight ``plant_weight``): the same with D = diag(M_seed(q)) and the rotor inertia included: the
      dimensionless error that enters the joint accelerations.
    - G: (G_rb(q) − G_seed(q))_j / s_j with s_j = √(mean_q G_seed,j² + (0.01 N·m)²): relative per joint, the
      floor standing in for the joints where the seed's gravity torque is zero (4 and 6 here) or tiny (5).
    - regulariser (weight ``reg_weight``): mass relative to its start value, COM in units of 2 cm, second
      moments about the COM relative to their start trace, toward the consensus start (keeps the unobservable
      directions, e.g. everything of link 1 but its axial inertia, physical and near the published bodies).

    The data blocks are linear in the standard parameters π (A·π − b); they are compressed once by a QR
    factorisation (‖Aπ − b‖² = ‖Rπ − Qᵀb‖² + const), so every iteration costs a 60×60 product.

    :param n_samples: number of configurations (q4 = q5 = q6 = 0, uniform within the seed's limits).
    :param seed: seed of ``np.random.default_rng``.
    :param reg_weight: weight of the regulariser (dimensionless).
    :param g_weight: weight of the gravity block relative to the mass-matrix blocks.
    :param plant_weight: weight of the plant-M block relative to the rigid-body-M block.
    """
    from armbench.envs.dynamics import load_model

    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    seed_model = load_model("puma560")
    im = np.array([seed_model.params[f"Im{i}"] for i in range(1, 7)])
    q = sample_fit_configurations(rng, n_samples)
    M_seed, G_seed = seed_model.mass_matrix(q), seed_model.gravity(q)
    M_target = M_seed - np.diag(im)
    YM, YG = regressor(q)
    B = len(q)

    iu = np.triu_indices(N_DOF)
    offdiag = np.where(iu[0] == iu[1], 1.0, math.sqrt(2.0))
    blocks_a, blocks_b = [], []
    for D, w in (
        (np.diagonal(M_target, axis1=-2, axis2=-1), 1.0),
        (np.diagonal(M_seed, axis1=-2, axis2=-1), plant_weight),
    ):
        if np.any(D <= 0):
            raise ValueError("the seed model's rigid-body diagonal must be positive for the scaling")
        d = np.sqrt(D)
        w_m = w * offdiag / (d[:, iu[0]] * d[:, iu[1]]) / math.sqrt(B)  # (B, 21)
        blocks_a.append((YM[:, iu[0], iu[1], :] * w_m[..., None]).reshape(-1, 60))
        blocks_b.append((M_target[:, iu[0], iu[1]] * w_m).ravel())
    s_g = np.sqrt(np.mean(G_seed**2, axis=0) + 0.01**2)
    w_g = g_weight / s_g / math.sqrt(B)
    blocks_a.append((YG * w_g[:, None]).reshape(-1, 60))
    blocks_b.append((G_seed * w_g).ravel())
    A, b = np.concatenate(blocks_a), np.concatenate(blocks_b)
    Q, R = np.linalg.qr(A)
    qtb = Q.T @ b
    const = max(float(b @ b - qtb @ qtb), 0.0)

    initial = consensus_links()
    theta0 = np.concatenate([_cholesky_of(link) for link in initial])
    free = np.ones(60, bool)
    free[[30, 40, 50]] = False  # wrist masses m4..m6 stay at the consensus values (L00 = √m fixed)
    ref = []
    for link in initial:
        sigma_c0 = 0.5 * np.trace(link.inertia) * np.eye(3) - link.inertia
        ref.append((link.mass, link.com, sigma_c0, max(float(np.trace(sigma_c0)), 1e-9)))
    iu3 = np.triu_indices(3)

    def full(x: np.ndarray) -> np.ndarray:
        th = theta0.copy()
        th[free] = x
        return th

    def regulariser(th: np.ndarray, with_jac: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
        """10 residuals per link (mass, COM, second moments about the COM) and their Jacobian (60, 60)."""
        out, jac = [], np.zeros((60, 60)) if with_jac else None
        for i, (m0, c0, sigma_c0, tr0) in enumerate(ref):
            L = np.zeros((4, 4))
            L[_TRIL] = th[10 * i : 10 * i + 10]
            l00, col, Ls = L[0, 0], L[1:, 0], L[1:, 1:]
            sigma_c = Ls @ Ls.T  # second moments about the COM
            out += [[(l00**2 - m0) / m0], (col / l00 - c0) / 0.02, (sigma_c - sigma_c0)[iu3] / tr0]
            if with_jac:
                r0 = 10 * i
                for k, (a, b_) in enumerate(zip(*_TRIL, strict=True)):
                    if a == 0:  # L00
                        jac[r0, r0 + k] = 2 * l00 / m0
                        jac[r0 + 1 : r0 + 4, r0 + k] = -col / l00**2 / 0.02
                    elif b_ == 0:  # COM column
                        jac[r0 + a, r0 + k] = 1 / l00 / 0.02
                    else:
                        E = np.zeros((3, 3))
                        E[a - 1, b_ - 1] = 1.0
                        jac[r0 + 4 : r0 + 10, r0 + k] = (E @ Ls.T + Ls @ E.T)[iu3] / tr0
        return reg_weight * np.concatenate(out), (reg_weight * jac if with_jac else None)

    def parts(th: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pis, jacs = zip(*(_pi_from_cholesky(th[10 * i : 10 * i + 10]) for i in range(N_DOF)), strict=True)
        dpi = np.zeros((60, 60))
        for i, jac in enumerate(jacs):
            dpi[10 * i : 10 * i + 10, 10 * i : 10 * i + 10] = jac
        return np.concatenate(pis), dpi

    def fun(x: np.ndarray) -> np.ndarray:
        th = full(x)
        return np.concatenate([R @ parts(th)[0] - qtb, regulariser(th)[0]])

    def jac(x: np.ndarray) -> np.ndarray:
        th = full(x)
        return np.concatenate([R @ parts(th)[1], regulariser(th, with_jac=True)[1]])[:, free]

    # the fit converges in ~200 iterations; beyond that it creeps along the regularised unobservable ones
    sol = least_squares(
        fun,
        theta0[free],
        jac=jac,
        method="trf",
        x_scale="jac",
        xtol=1e-10,
        ftol=1e-8,
        gtol=1e-10,
        max_nfev=3000,
        verbose=verbose,
    )
    th = full(sol.x)
    links = [_link_from_cholesky(th[10 * i : 10 * i + 10]) for i in range(N_DOF)]
    return FitResult(
        links,
        initial,
        im,
        q,
        float(sol.cost + 0.5 * const),
        0.5 * const,
        int(sol.nfev),
        str(sol.message),
        time.perf_counter() - t0,
    )


# --- figures ------------------------------------------------------------------------------------------------
def agreement(
    links: Sequence[LinkInertia],
    q: np.ndarray,
    g_floor: float | None = None,
    rng: np.random.Generator | None = None,
) -> dict[str, np.ndarray]:
    """Per-configuration errors of the rigid body (+ rotor inertia) against the seed model at ``q`` (B, 6).

    - ``M``: ‖M_rb + diag(Im) − M_seed‖_F / ‖M_seed‖_F;
    - ``G``: ‖G_rb − G_seed‖₂ / max(‖G_seed‖₂, floor), floor = ``g_floor`` or 10 % of the set's RMS ‖G_seed‖₂
      (the gravity torque passes through zero where the arm balances; see tests/test_puma_urdf.py);
    - ``G_rms``: ‖G_rb − G_seed‖₂ / RMS_q ‖G_seed‖₂ (the measure of :mod:`armbench.envs.dynamics.compare`);
    - ``qdd`` (with ``rng``): ‖q̈ − q̈_seed‖₂ / ‖q̈_seed‖₂ at q̇ = 0 for a torque drawn uniformly within the
      seed's torque limits, q̈ = M⁻¹(τ − G);
    - ``qdd_bound``: ‖M⁻¹·(M − M_seed)‖₂ (spectral norm), the largest relative q̈ error any torque can produce
      through the mass matrix (q̈ − q̈_seed = −M⁻¹·(M − M_seed)·q̈_seed at equal τ − G).
    """
    from armbench.envs.dynamics import load_model

    seed_model = load_model("puma560")
    im = np.array([seed_model.params[f"Im{i}"] for i in range(1, 7)])
    M_seed, G_seed = seed_model.mass_matrix(q), seed_model.gravity(q)
    M = mass_matrix(q, links) + np.diag(im)
    G = gravity(q, links)
    rms = math.sqrt(np.mean(np.sum(G_seed**2, -1)))
    floor = 0.1 * rms if g_floor is None else g_floor
    dg = np.linalg.norm(G - G_seed, axis=-1)
    out = {
        "M": np.linalg.norm(M - M_seed, axis=(-2, -1)) / np.linalg.norm(M_seed, axis=(-2, -1)),
        "G": dg / np.maximum(np.linalg.norm(G_seed, axis=-1), floor),
        "G_rms": dg / rms,
    }
    out["qdd_bound"] = np.linalg.norm(np.linalg.solve(M, M - M_seed), ord=2, axis=(-2, -1))
    if rng is not None:
        torque = seed_model.limits.torque
        tau = rng.uniform(-torque, torque, size=G.shape)
        qdd = np.linalg.solve(M, (tau - G)[..., None])[..., 0]
        qdd_seed = np.linalg.solve(M_seed, (tau - G_seed)[..., None])[..., 0]
        out["qdd"] = np.linalg.norm(qdd - qdd_seed, axis=-1) / np.linalg.norm(qdd_seed, axis=-1)
    return out


def printed_zero_couplings(links: Sequence[LinkInertia], q: np.ndarray) -> dict[str, float]:
    """Max over ``q`` of |M_rb,ij| / √(M_seed,ii·M_seed,jj) for the entries the printed model sets to zero
    (dimensionless; the seed's diagonal includes the rotor inertia)."""
    from armbench.envs.dynamics import load_model

    M_seed = load_model("puma560").mass_matrix(q)
    M = mass_matrix(q, links)
    d = np.sqrt(np.diagonal(M_seed, axis1=-2, axis2=-1))
    out = {}
    for i in range(N_DOF):
        for j in range(i + 1, N_DOF):
            if np.all(M_seed[:, i, j] == 0.0):
                out[f"A{i + 1}{j + 1}"] = float(np.max(np.abs(M[:, i, j]) / (d[:, i] * d[:, j])))
    return out


def implied_akb_constants(
    links: Sequence[LinkInertia], n: int = 200, seed: int = 1
) -> list[tuple[str, float, float]]:
    """The identifiable combinations of the AKB constants that a rigid body implies, vs the seed's values.

    At q4 = q5 = q6 = 0 the printed model's entries are linear in a few trigonometric functions of q2, q3
    whose coefficients are combinations of the constants (e.g. the c2·s23 coefficient of A11 is 2·(I5 + I16)).
    Each combination is recovered from the rigid body by least squares over random (q2, q3). Also listed: the
    largest entries the printed model sets to zero (|A14| etc., max over the samples).

    :returns: (name, seed value, rigid-body value) rows; kg·m² or N·m.
    """
    from armbench.envs.dynamics import load_model

    p = load_model("puma560").params
    rng = np.random.default_rng(seed)
    q = np.zeros((n, N_DOF))
    q[:, 1] = rng.uniform(-np.pi, np.pi, n)
    q[:, 2] = rng.uniform(-np.pi, np.pi, n)
    M, G = mass_matrix(q, links), gravity(q, links)
    s2, c2, s3, c3 = np.sin(q[:, 1]), np.cos(q[:, 1]), np.sin(q[:, 2]), np.cos(q[:, 2])
    s23, c23 = np.sin(q[:, 1] + q[:, 2]), np.cos(q[:, 1] + q[:, 2])
    one = np.ones(n)

    def fit(y: np.ndarray, basis: list[np.ndarray]) -> np.ndarray:
        return np.linalg.lstsq(np.stack(basis, -1), y, rcond=None)[0]

    rows: list[tuple[str, float, float]] = []
    k = fit(M[:, 0, 0], [one, c2**2, s23**2, s23 * c23, s2 * c2, c2 * c23, c2 * s23])
    rows += [
        ("A11: I1 (const)", p["I1"], k[0]),
        ("A11 c2²: I3", p["I3"], k[1]),
        ("A11 s23²: I7 + I21 + 2·I15", p["I7"] + p["I21"] + 2 * p["I15"], k[2]),
        ("A11 s23·c23: I10 + 2·I22", p["I10"] + 2 * p["I22"], k[3]),
        ("A11 s2·c2: I11", p["I11"], k[4]),
        ("A11 c2·c23: 2·I12", 2 * p["I12"], k[5]),
        ("A11 c2·s23: 2·(I5 + I16)", 2 * (p["I5"] + p["I16"]), k[6]),
    ]
    k = fit(M[:, 0, 1], [s2, c2, s23, c23])
    rows += [
        ("A12 s2: I4", p["I4"], k[0]),
        ("A12 c2: I9", p["I9"], k[1]),
        ("A12 s23: I13", p["I13"], k[2]),
        ("A12 c23: I8 − I18", p["I8"] - p["I18"], k[3]),
    ]
    k = fit(M[:, 0, 2], [s23, c23])
    rows += [("A13 s23: I13", p["I13"], k[0]), ("A13 c23: I8 − I18", p["I8"] - p["I18"], k[1])]
    k = fit(M[:, 1, 1], [one, s3, c3])
    rows += [
        ("A22 − Im2 (const): I2 + I6 + 2·I15", p["I2"] + p["I6"] + 2 * p["I15"], k[0]),
        ("A22 s3: 2·(I5 + I16)", 2 * (p["I5"] + p["I16"]), k[1]),
        ("A22 c3: 2·I12", 2 * p["I12"], k[2]),
    ]
    k = fit(M[:, 1, 2], [one, s3, c3])
    rows += [
        ("A23 const: I6 + 2·I15", p["I6"] + 2 * p["I15"], k[0]),
        ("A23 s3: I5 + I16", p["I5"] + p["I16"], k[1]),
        ("A23 c3: I12", p["I12"], k[2]),
    ]
    rows += [
        ("A33 − Im3: I6 + 2·I15", p["I6"] + 2 * p["I15"], float(np.mean(M[:, 2, 2]))),
        ("A35: I15 + I17", p["I15"] + p["I17"], float(np.mean(M[:, 2, 4]))),
        ("A44 − Im4: I14", p["I14"], float(np.mean(M[:, 3, 3]))),
        ("A55 − Im5: I17", p["I17"], float(np.mean(M[:, 4, 4]))),
        ("A66 − Im6: I23", p["I23"], float(np.mean(M[:, 5, 5]))),
    ]
    k = fit(G[:, 1], [c2, s23, s2, c23])
    rows += [
        ("G2 c2: g1", p["g1"], k[0]),
        ("G2 s23: g2 + g5", p["g2"] + p["g5"], k[1]),
        ("G2 s2: g3", p["g3"], k[2]),
        ("G2 c23: g4", p["g4"], k[3]),
    ]
    k = fit(G[:, 2], [s23, c23])
    rows += [("G3 s23: g2 + g5", p["g2"] + p["g5"], k[0]), ("G3 c23: g4", p["g4"], k[1])]
    k = fit(G[:, 4], [s23, c23])
    rows += [("G5 s23: g5", p["g5"], k[0]), ("G5 c23: 0", 0.0, k[1])]
    for i, j in ((0, 3), (0, 4), (0, 5), (1, 3), (1, 4), (1, 5), (2, 3), (2, 5), (3, 4), (3, 5), (4, 5)):
        rows.append((f"max |A{i + 1}{j + 1}| (printed 0)", 0.0, float(np.abs(M[:, i, j]).max())))
    rows += [
        ("max |G4| (printed 0 here)", 0.0, float(np.abs(G[:, 3]).max())),
        ("max |G6| (printed 0)", 0.0, float(np.abs(G[:, 5]).max())),
    ]
    return rows


def rigid_body_identities(g: float = GRAVITY) -> list[tuple[str, float, float]]:
    """Exact relations every rigid body obeys between the printed model's M and G constants (at
    q4 = q5 = q6 = 0), evaluated at the seed's constants: (relation, left side, right side).

    - A23 = A33 + (p3 − p2)·(first moment of links 3–6 about the elbow axis) and G3 is that first moment under
      gravity, so the s3 and c3 coefficients of A23 fix the s23 and c23 coefficients of G3:
      g4 = −g·I12/a2 and g2 + g5 = −g·(I5 + I16)/a2.
    - Likewise A35 − A55 = (p5 − p3)·(first moment of links 5–6 about the wrist centre) and G5 is that moment
      under gravity: I15 = −(d4·g5 + a3·k)/g with k the c23 coefficient of G5 (the printed model: k = 0).
    """
    from armbench.envs.dynamics import load_model

    p = load_model("puma560").params
    a2, a3, d4 = DH_A[1], DH_A[2], DH_D[3]
    return [
        ("g4 = −g·I12/a2", p["g4"], -g * p["I12"] / a2),
        ("g2 + g5 = −g·(I5 + I16)/a2", p["g2"] + p["g5"], -g * (p["I5"] + p["I16"]) / a2),
        ("I15 = −(d4·g5 + a3·0)/g", p["I15"], -(d4 * p["g5"] + a3 * 0.0) / g),
    ]


# --- writing ------------------------------------------------------------------------------------------------
def _fmt(x: float) -> str:
    return "0" if abs(x) < 1e-15 else f"{x:.10g}"


def _vec(v: Sequence[float]) -> str:
    return " ".join(_fmt(float(x)) for x in v)


def _rpy_z_to_x() -> str:
    return "0 1.5707963267948966 0"


def build_urdf(links: Sequence[LinkInertia], limits: JointLimits) -> str:
    """URDF text for the fitted links (D-H frame parameters) and the seed's joint limits.

    URDF link i's frame is D-H frame i−1 rotated by θi, so link i's inertial origin is D_i·c with
    D_i = Tz(d_i)·Tx(a_i)·Rx(α_i) and its tensor R_D·I·R_Dᵀ (written with rpy = 0, full tensor).
    """
    robot = ET.Element("robot", name="puma560")
    robot.append(
        ET.Comment(
            " PUMA 560, generated by armbench.envs.robots.identify_puma (do not edit by hand). Kinematics: "
            "seed 000 Table 2 as standard D-H (z0 up, q = 0: upper arm horizontal, forearm up). Inertial "
            "parameters fitted so that this rigid body plus the rotor inertia in puma560.yaml reproduces the "
            "seed closed-form model. "
        )
    )

    def add_link(name: str, link: LinkInertia | None, shapes: list[tuple[float, float, str, str]]) -> None:
        el = ET.SubElement(robot, "link", name=name)
        inertial = ET.SubElement(el, "inertial")
        if link is None:  # massless-ish placeholder (fixed base / flange frame)
            ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
            ET.SubElement(inertial, "mass", value="0")
            ET.SubElement(inertial, "inertia", ixx="0", ixy="0", ixz="0", iyy="0", iyz="0", izz="0")
        else:
            ET.SubElement(inertial, "origin", xyz=_vec(link.com), rpy="0 0 0")
            ET.SubElement(inertial, "mass", value=_fmt(link.mass))
            I_ = link.inertia
            ET.SubElement(
                inertial,
                "inertia",
                ixx=_fmt(I_[0, 0]),
                ixy=_fmt(I_[0, 1]),
                ixz=_fmt(I_[0, 2]),
                iyy=_fmt(I_[1, 1]),
                iyz=_fmt(I_[1, 2]),
                izz=_fmt(I_[2, 2]),
            )
        for radius, length, xyz, rpy in shapes:
            for tag in ("visual", "collision"):
                v = ET.SubElement(el, tag)
                ET.SubElement(v, "origin", xyz=xyz, rpy=rpy)
                geom = ET.SubElement(v, "geometry")
                ET.SubElement(geom, "cylinder", radius=_fmt(radius), length=_fmt(length))

    # approximate geometry of the real arm (radius, length, origin xyz, rpy), in each URDF link frame
    shapes: dict[str, list[tuple[float, float, str, str]]] = {
        "base_link": [(0.09, 0.60, "0 0 -0.37", "0 0 0")],
        "link1": [(0.09, 0.14, "0 0 0", "0 0 0")],
        "link2": [
            (0.08, 0.25, "0 0 0.085", "0 0 0"),
            (0.06, DH_A[1], f"{_fmt(DH_A[1] / 2)} 0 {_fmt(DH_D[1])}", _rpy_z_to_x()),
        ],
        "link3": [
            (0.06, 0.16, "0 0 0", "0 0 0"),
            (0.04, 0.34, f"{_fmt(DH_A[2])} -0.21 0", "1.5707963267948966 0 0"),
        ],
        "link4": [(0.045, 0.08, f"0 0 {_fmt(DH_D[3] - 0.04)}", "0 0 0")],
        "link5": [(0.035, 0.08, "0 0 0", "0 0 0")],
        "link6": [(0.03, DH_D[5], f"0 0 {_fmt(DH_D[5] / 2)}", "0 0 0")],
        "ee_link": [],
    }
    add_link("base_link", None, shapes["base_link"])
    for i, link in enumerate(links):
        D = dh_fixed_transform(i)
        add_link(f"link{i + 1}", link.transformed(D), shapes[f"link{i + 1}"])
    add_link("ee_link", None, [])

    def joint_origin(i: int) -> dict[str, str]:
        """Origin of joint i+1 in URDF link i's frame: D_i (0-based i-1); identity for joint 1."""
        if i == 0:
            return {"xyz": "0 0 0", "rpy": "0 0 0"}
        j = i - 1
        return {"xyz": f"{_fmt(DH_A[j])} 0 {_fmt(DH_D[j])}", "rpy": f"{_fmt(DH_ALPHA[j])} 0 0"}

    parent = "base_link"
    for i in range(N_DOF):
        j = ET.SubElement(robot, "joint", name=f"joint{i + 1}", type="revolute")
        ET.SubElement(j, "parent", link=parent)
        ET.SubElement(j, "child", link=f"link{i + 1}")
        ET.SubElement(j, "origin", **joint_origin(i))
        ET.SubElement(j, "axis", xyz="0 0 1")
        ET.SubElement(
            j,
            "limit",
            lower=_fmt(limits.position_low[i]),
            upper=_fmt(limits.position_high[i]),
            effort=_fmt(limits.torque[i]),
            velocity=_fmt(limits.velocity[i]),
        )
        parent = f"link{i + 1}"
    j = ET.SubElement(robot, "joint", name="flange", type="fixed")
    ET.SubElement(j, "parent", link="link6")
    ET.SubElement(j, "child", link="ee_link")
    ET.SubElement(j, "origin", **joint_origin(N_DOF))
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def links_from_urdf(path: str | os.PathLike = URDF_PATH) -> list[LinkInertia]:
    """The six arm links' inertial parameters read back from a URDF written by :func:`build_urdf`, in the
    D-H link frames.

    Assumes the inertial frames have rpy = 0 (as written) and that link i's URDF frame is D-H frame i−1
    rotated by θi (the layout of :func:`build_urdf`).
    """
    root = ET.parse(path).getroot()
    out = []
    for i in range(N_DOF):
        el = root.find(f"link[@name='link{i + 1}']/inertial")
        if el is None:
            raise ValueError(f"{path}: link{i + 1} has no <inertial>")
        origin = el.find("origin")
        if origin is not None and any(abs(float(x)) > 0 for x in origin.get("rpy", "0 0 0").split()):
            raise ValueError(f"{path}: link{i + 1} inertial rpy must be 0")
        com = np.array(
            [float(x) for x in (origin.get("xyz", "0 0 0") if origin is not None else "0 0 0").split()]
        )
        mass = float(el.find("mass").get("value"))
        a = {k: float(el.find("inertia").get(k)) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        tensor = np.array(
            [[a["ixx"], a["ixy"], a["ixz"]], [a["ixy"], a["iyy"], a["iyz"]], [a["ixz"], a["iyz"], a["izz"]]]
        )
        out.append(LinkInertia(mass, com, tensor).transformed(np.linalg.inv(dh_fixed_transform(i))))
    return out


def build_yaml(
    fit: FitResult,
    figures: dict[str, dict[str, float]],
    constants: list[tuple[str, float, float]],
    identities: list[tuple[str, float, float]],
    limits: JointLimits,
) -> str:
    """Text of ``puma560.yaml``: what the URDF cannot hold (rotor inertia), limits, sources, fit figures."""
    import yaml

    def f(x: float) -> float:
        return float(f"{x:.6g}")

    sources = {
        "rotor_inertia": "Im1..Im6 of Armstrong, Khatib & Burdick (ICRA 1986) via seed 000 Table 3 "
        "(kg·m², reflected to the joint side); the plant adds them to the diagonal of M (a URDF cannot)",
        "torque_limits": "peak joint torques of the real arm (puma560_seed.PEAK_TORQUE), N·m",
        "velocity_limits": "armbench's choice (puma560_seed.VELOCITY_LIMIT), rad/s",
        "position_limits": "puma560_seed.POSITION_LIMITS_DEG in this joint convention, rad",
        "kinematics": "seed 000 Table 2 read as standard D-H, T_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i), "
        "z0 up: alpha = (-pi/2, 0, pi/2, -pi/2, pi/2, 0), a = (0, 0.4318, 0.0203, 0, 0, 0) m, "
        "d = (0, 0.14909, 0, 0.43307, 0, 0.05625) m; URDF link i frame = D-H frame i-1 rotated by q_i; "
        "joint angles mean the same as in the seed model (q = 0: upper arm horizontal, forearm up)",
        "inertial": "least-squares fit (armbench.envs.robots.identify_puma) of the Cholesky factors of the "
        "links' pseudo-inertias to the seed model's M(q) - diag(Im) and G(q) (AKB constants, g = 9.81) at "
        "q4 = q5 = q6 = 0, starting from and weakly regularised toward the Corke & Armstrong-Helouvry (1994) "
        "consensus set mirrored into this convention (its link 3 projected onto the triangle inequality, "
        "which its moments 0.066, 0.086, 0.0125 violate)",
        "wrist_masses": "m4, m5, m6 fixed at the consensus 0.82, 0.34, 0.09 kg (the seed sees only their sum "
        "with m3)",
        "link1": f"mass {LINK1_PLACEHOLDER_MASS} kg is a placeholder (unobservable with a fixed base); "
        "only its inertia about the joint-1 axis is fitted (it enters I1)",
        "gravity": "9.81 m/s² along -z; the AKB constants imply 9.77 (g4 = -g I12/a2) and 9.80 "
        "(g2 + g5 = -g (I5 + I16)/a2), within their tolerances",
        "visual_collision": "cylinders of roughly the real arm's size; not used by the dynamics",
    }
    row = {n: (a, b) for n, a, b in constants}
    zeros = printed_zero_couplings(fit.links, fit.q_fit)
    i23 = row["A66 − Im6: I23"]
    not_reproducible = [
        "The seed constants break three exact rigid-body identities (rigid_body_identities): "
        + "; ".join(f"{n}: {a:.6g} vs {b:.6g} ({(b - a) / a:+.2%})" for n, a, b in identities)
        + ". The fit splits each difference between the two sides.",
        "The printed A(q) sets entries to zero that no rigid body with its other constants has zero: "
        "A46 = A66 - Im6 = I23 exactly at q5 = 0 (the joint-4 and joint-6 axes coincide), so the fit takes "
        f"I23 = {i23[1]:.4g} ({(i23[1] - i23[0]) / i23[0]:+.1%}); A25 (~ I15 + I17 + I16 s3, max "
        f"{row['max |A25| (printed 0)'][1]:.2g}), A14 (~ I14, max {row['max |A14| (printed 0)'][1]:.2g}) and "
        f"A15 (~ I18, max {row['max |A15| (printed 0)'][1]:.2g}) belong to AKB's full model but not to the "
        "printed one. Largest |A_ij| / sqrt(A_ii A_jj) (with rotor inertia) of the printed zeros: "
        + ", ".join(f"{k} {v:.1e}" for k, v in sorted(zeros.items(), key=lambda kv: -kv[1])[:4])
        + "; they, not the fitted constants, limit the joint-acceleration agreement.",
    ]
    doc = {
        "robot": "puma560",
        "urdf": "puma560.urdf",
        "gravity": GRAVITY,
        "rotor_inertia": [float(x) for x in fit.rotor_inertia],
        "torque_limits": [float(x) for x in limits.torque],
        "velocity_limits": [float(x) for x in limits.velocity],
        "position_limits": {
            "lower": [f(x) for x in limits.position_low],
            "upper": [f(x) for x in limits.position_high],
        },
        "sources": sources,
        "fit": {
            "samples": int(len(fit.q_fit)),
            "cost": f(fit.cost),
            "irreducible_cost": f(fit.irreducible_cost),
            "function_evaluations": fit.nfev,
            "error_measures": "M: ||M_urdf + diag(Im) - M_seed||_F / ||M_seed||_F per configuration; "
            "G: ||G_urdf - G_seed||_2 / max(||G_seed||_2, 0.1 RMS ||G_seed||_2); "
            "G_rms: ||G_urdf - G_seed||_2 / RMS ||G_seed||_2 (armbench.envs.dynamics.compare); "
            "200 fresh random configurations each",
            "figures": {k: {kk: f(vv) for kk, vv in v.items()} for k, v in figures.items()},
            "not_reproducible": not_reproducible,
        },
        "implied_akb_constants": [{"term": n, "seed": f(a), "urdf": f(b)} for n, a, b in constants],
        "links": [
            {
                "name": f"link{i + 1}",
                "frame": f"D-H frame {i + 1}",
                "mass": f(link.mass),
                "com": [f(x) for x in link.com],
                "inertia_about_com": [[f(x) for x in row] for row in link.inertia],
                "principal_moments": [f(x) for x in link.principal_moments()],
            }
            for i, link in enumerate(fit.links)
        ],
    }
    header = (
        "# PUMA 560 robot data for the URDF plant: what puma560.urdf cannot hold, and where every number\n"
        "# comes from. Generated by `python -m armbench.envs.robots.identify_puma`: do not edit by hand.\n"
        "# Units: kg, m, kg·m², N·m, rad, rad/s.\n"
    )
    return header + yaml.safe_dump(doc, sort_keys=False, allow_unicode=True, width=110)


def _table(fit: FitResult) -> str:
    lines = [
        "link   mass[kg]   com x,y,z [m] (D-H frame)        principal moments about COM [kg·m²]   consistent"
    ]
    for i, (link, init) in enumerate(zip(fit.links, fit.initial, strict=True)):
        pm = link.principal_moments()
        lines.append(
            f"{i + 1:>4}  {link.mass:9.4f}   {link.com[0]:+.4f} {link.com[1]:+.4f} {link.com[2]:+.4f}"
            f"          {pm[0]:.3e} {pm[1]:.3e} {pm[2]:.3e}   {link.is_physically_consistent()}"
        )
        pm0 = init.principal_moments()
        lines.append(
            f"  (start {init.mass:7.4f}   {init.com[0]:+.4f} {init.com[1]:+.4f} {init.com[2]:+.4f}"
            f"          {pm0[0]:.3e} {pm0[1]:.3e} {pm0[2]:.3e})"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> FitResult:
    """Fit, print the figures, write puma560.urdf and puma560.yaml."""
    from armbench.envs.dynamics import load_model

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=400, help="configurations for the fit")
    ap.add_argument("--seed", type=int, default=0, help="seed of np.random.default_rng")
    ap.add_argument("--no-write", action="store_true", help="fit and print only")
    args = ap.parse_args(argv)

    fit = identify(args.samples, args.seed)
    print(
        f"fit: {len(fit.q_fit)} configurations, cost {fit.cost:.4e} (of which {fit.irreducible_cost:.4e} "
        f"out of reach of any parameters), {fit.nfev} evaluations, {fit.seconds:.1f} s ({fit.message})"
    )
    print(_table(fit))

    limits = load_model("puma560").limits
    rng = np.random.default_rng(args.seed + 1)
    q_valid = sample_fit_configurations(rng, 200)
    q_full = limits.sample_positions(rng, 200)
    figures: dict[str, dict[str, float]] = {}
    for label, q in (("start_q456_zero", q_valid), ("fit_q456_zero", q_valid), ("fit_full_range", q_full)):
        ag = agreement(
            fit.initial if label.startswith("start") else fit.links,
            q,
            rng=np.random.default_rng(args.seed + 2),
        )
        figures[label] = {
            f"{k}_{s}": float(fn(v))
            for k, v in ag.items()
            for s, fn in (("median", np.median), ("max", np.max))
        }
    print("\nrelative errors vs the seed model (200 fresh configurations each; q̈ for random torques):")
    for label, v in figures.items():
        print(
            f"  {label}: M median {v['M_median']:.3%} max {v['M_max']:.3%} | "
            f"G median {v['G_median']:.3%} max {v['G_max']:.3%} | "
            f"G/RMS median {v['G_rms_median']:.3%} max {v['G_rms_max']:.3%}\n"
            f"  {'':{len(label)}}  q̈(q̇=0) median {v['qdd_median']:.3%} max {v['qdd_max']:.3%} | "
            f"worst-case q̈ bound median {v['qdd_bound_median']:.3%} max {v['qdd_bound_max']:.3%}"
        )

    constants = implied_akb_constants(fit.links)
    print("\nAKB constants (identifiable combinations) implied by the fitted rigid body:")
    print(f"  {'term':<40} {'seed':>11} {'rigid body':>11} {'diff':>8}")
    for name, a, b in constants:
        rel = f"{(b - a) / a:+.2%}" if a != 0 else ""
        print(f"  {name:<40} {a:>11.5g} {b:>11.5g} {rel:>8}")

    identities = rigid_body_identities()
    print("\nrigid-body identities at the seed's constants (g = 9.81): left side, right side")
    for name, lhs, rhs in identities:
        print(f"  {name:<40} {lhs:>11.5g} {rhs:>11.5g} {(rhs - lhs) / lhs:+8.2%}")

    if not args.no_write:
        write_text_atomically(URDF_PATH, build_urdf(fit.links, limits))
        write_text_atomically(YAML_PATH, build_yaml(fit, figures, constants, identities, limits))
        print(f"\nwrote {URDF_PATH} and {YAML_PATH}")
    return fit


if __name__ == "__main__":
    main()
