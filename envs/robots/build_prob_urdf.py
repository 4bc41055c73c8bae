"""Write ``prob.urdf`` and ``prob.yaml``: the rigid-body P-Rob beside seed 002's closed-form model.

    python -m armbench.envs.robots.build_prob_urdf

The arm (seed joint order and angles, see :mod:`armbench.envs.dynamics.prob_seed`)
----------------------------------------------------------------------------------
``base_link`` (fixed) –joint1 (axis +z at the origin)→ ``link1``, a vertical column of length L1 –joint2 (axis
−y at its top)→ ``link2`` along +x, length l2 –joint3 (axis −y)→ ``link3`` along +x, length l3 –joint4 (axis
+z of link 3, at its tip)→ ``link4`` along its +z, length L4 –joint5 (axis −y at its top)→ ``link5`` along +x,
length l5 –joint6 (axis +z of link 5, at its tip)→ ``link6`` along its +z, length L6 –fixed→ ``ee_link`` (the
tool flange).

At q = 0 this is the seed's pose (links 2, 3, 5 horizontal along +x, links 1, 4, 6 vertical); the −y axes make
a positive θ2, θ3, θ5 raise the link, the +z axes make θ1, θ4, θ6 turn counter-clockwise seen from above, as
in the seed. Gravity acts along −z of the world. Each link's centre of mass is at its middle and its mass is
the seed's.

How it relates to Assumption 1
------------------------------
A rigid chain cannot keep links 4 and 6 vertical by itself: link 4 is vertical iff θ2 + θ3 = 0, and link 6
then iff θ5 = 0. On those configurations (``prob_seed.assumption1_configurations``: θ3 = −θ2, θ5 = 0, θ1,
θ2, θ4, θ6 free) the COM positions of the seed (corrected eqs 9–14) and of the URDF coincide when in addition
θ4 = 0 (``wrist_in_plane=True``); for θ4 ≠ 0 the rigid joint 4 swings links 5 and 6 out of the arm's plane,
which the seed ignores. What remains different on the Assumption-1 set, and cannot be removed by any rigid
body:

- G: equal for θ4 = 0; otherwise rows 2 and 3 differ by (1 − cos θ4)(m5/2 + m6) g l5 (links 5, 6 swung aside).
- M: the seed has M14 = M44 = I4 + I6, but the rigid joint 4 also carries links 5 and 6 around its axis
  (M44 += m5 l5²/4 + m6 l5² + I5zz, M14 += their coupling with joint 1); when links 4 and 6 tilt (θ̇2, θ̇3,
  θ̇5 ≠ 0) their lengths L4, L6 move the COMs above them sideways, which the seed's vertical-link kinematics
  never does (terms in L4, L6 in the (2, 3, 5) block); and every link has some inertia about every axis
  (below).

Inertia tensors (centroidal, in the link frame; chosen to match the seed's rotational terms where possible)
-----------------------------------------------------------------------------------------------------------
The seed gives one moment per link, about one axis, and none about the others, which no body satisfies (the
triangle inequality I_a ≤ I_b + I_c): the free moments are made as small as the inequality allows.

- link1: I_zz = I1 (turns about z only, so the other moments never enter M); I_xx = I_yy from a solid cylinder
  of mass M1 with I_zz = I1 and height L1.
- link2: I_yy = I2 (pitch). The seed has no yaw inertia, but I_xx + I_zz ≥ I2 and link 2's pitch varies on the
  Assumption-1 set, so its yaw moment is I_xx s2² + I_zz c2² ≥ min(I_xx, I_zz). Chosen: a rod along the link
  (I_xx = YAW_FRACTION·I2, I_zz = I2), the natural tensor: its extra yaw inertia I2 c2² is largest where M11
  is.
- link3, link5: I_yy = I_i (pitch); horizontal on the Assumption-1 set, so their yaw axis is the link frame's
  z: I_zz = YAW_FRACTION·I_i (small, > 0) and I_xx = I_i (forced by the triangle inequality). Their rotational
  kinetic energy then equals the seed's ½ I_i (θ̇2+θ̇3[+θ̇5])² on the set with θ4 = 0, up to the small I_zz.
  (Mass spread along a vertical line through the link's middle: the only distribution with pitch inertia I_i
  and no yaw inertia.)
- link4, link6: I_zz = I_i (turning about their own vertical axis, the seed's term); I_xx = I_yy = I_i / 2
  (a thin disk: the smallest pitch/roll moments the triangle inequality allows, equal because the pitch axis
  turns with θ4, θ6).
- ee_link: the tool flange frame, a token body (a 2 cm cube of EE_MASS = 1e-6 kg, so that its tensor is
  positive definite too); it changes M and G by less than 1e-6 relative.

``YAW_FRACTION`` = 0.01. ``prob.yaml`` holds what the URDF cannot: the rotor inertia (zero: the seed has
none), the torque limits and the source of every number.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from armbench.core.files import write_text_atomically
from armbench.envs.dynamics import prob_seed
from armbench.envs.dynamics.base import ParameterSet

#: the small moments that the seed leaves out, as a fraction of the link's seed moment
YAW_FRACTION = 0.01
#: kg, the token mass of the end-effector frame ``ee_link``
EE_MASS = 1e-6
_EE_SIZE = 0.02  # m, edge of the end-effector's box
ROBOTS_DIR = Path(__file__).resolve().parent
URDF_PATH = ROBOTS_DIR / "prob.urdf"
YAML_PATH = ROBOTS_DIR / "prob.yaml"

_RADIUS = {"link1": 0.05, "link2": 0.035, "link3": 0.03, "link4": 0.03, "link5": 0.025, "link6": 0.02}
_BASE_RADIUS, _BASE_HEIGHT = 0.10, 0.06  # m, visual/collision size of the fixed base


def link_inertias(
    params: ParameterSet | None = None, *, l4: float = prob_seed.L4, l6: float = prob_seed.L6
) -> dict[str, tuple[float, np.ndarray, np.ndarray]]:
    """``name -> (mass kg, COM m in the link frame, 3×3 centroidal inertia kg·m²)`` of every link.

    :param l4, l6: lengths of links 4 and 6, m.
    """
    p = params or prob_seed.default_parameters()
    f = YAW_FRACTION
    r1 = math.sqrt(2.0 * p["I1"] / prob_seed.M1)
    i1_side = prob_seed.M1 * (3 * r1**2 + prob_seed.L1**2) / 12.0
    base_mass = prob_seed.TOTAL_MASS - prob_seed.M1 - sum(p[k] for k in ("m2", "m3", "m4", "m5", "m6"))
    base_i = base_mass * np.diag([(3 * _BASE_RADIUS**2 + _BASE_HEIGHT**2) / 12] * 2 + [_BASE_RADIUS**2 / 2])
    return {
        "base_link": (base_mass, np.array([0.0, 0.0, _BASE_HEIGHT / 2]), base_i),
        "link1": (prob_seed.M1, np.array([0.0, 0.0, prob_seed.L1 / 2]), np.diag([i1_side, i1_side, p["I1"]])),
        "link2": (p["m2"], np.array([p["l2"] / 2, 0.0, 0.0]), np.diag([f * p["I2"], p["I2"], p["I2"]])),
        "link3": (p["m3"], np.array([p["l3"] / 2, 0.0, 0.0]), np.diag([p["I3"], p["I3"], f * p["I3"]])),
        "link4": (p["m4"], np.array([0.0, 0.0, l4 / 2]), np.diag([p["I4"] / 2, p["I4"] / 2, p["I4"]])),
        "link5": (p["m5"], np.array([p["l5"] / 2, 0.0, 0.0]), np.diag([p["I5"], p["I5"], f * p["I5"]])),
        "link6": (p["m6"], np.array([0.0, 0.0, l6 / 2]), np.diag([p["I6"] / 2, p["I6"] / 2, p["I6"]])),
        "ee_link": (EE_MASS, np.zeros(3), EE_MASS * _EE_SIZE**2 / 6 * np.eye(3)),
    }


def check_inertia(mass: float, inertia: np.ndarray) -> None:
    """Raise ``ValueError`` unless mass (kg) and tensor (kg·m²) are physically consistent: positive mass,
    symmetric positive definite tensor whose principal moments satisfy the triangle inequality."""
    if mass <= 0 or not np.allclose(inertia, inertia.T):
        raise ValueError("mass must be positive and the inertia tensor symmetric")
    ev = np.linalg.eigvalsh(inertia)
    if ev.min() <= 0:
        raise ValueError(f"inertia tensor not positive definite: eigenvalues {ev}")
    if ev[2] > ev[0] + ev[1] + 1e-15:
        raise ValueError(f"principal moments {ev} violate the triangle inequality")


def _fmt(v) -> str:
    return " ".join(f"{x:.10g}" for x in np.atleast_1d(v))


def _inertial(mass: float, com: np.ndarray, inertia: np.ndarray) -> str:
    i = inertia
    return (
        f'    <inertial>\n      <origin xyz="{_fmt(com)}" rpy="0 0 0"/>\n      <mass value="{mass:.10g}"/>\n'
        f'      <inertia ixx="{i[0, 0]:.10g}" ixy="{i[0, 1]:.10g}" ixz="{i[0, 2]:.10g}" iyy="{i[1, 1]:.10g}" '
        f'iyz="{i[1, 2]:.10g}" izz="{i[2, 2]:.10g}"/>\n    </inertial>\n'
    )


_COLORS = {"grey": "0.6 0.6 0.6 1", "orange": "0.9 0.5 0.1 1", "dark": "0.2 0.2 0.2 1"}


def _shape(geom: str, xyz: tuple[float, float, float], rpy: str, color: str) -> str:
    origin = f'<origin xyz="{_fmt(xyz)}" rpy="{rpy}"/>'
    return (
        f"    <visual>\n      {origin}\n      <geometry>{geom}</geometry>\n"
        f'      <material name="{color}"><color rgba="{_COLORS[color]}"/></material>\n    </visual>\n'
        f"    <collision>\n      {origin}\n      <geometry>{geom}</geometry>\n    </collision>\n"
    )


def _cylinder(
    radius: float, length: float, xyz: tuple[float, float, float], along_x: bool, color: str
) -> str:
    rpy = f"0 {math.pi / 2:.10g} 0" if along_x else "0 0 0"
    return _shape(f'<cylinder radius="{radius:.10g}" length="{length:.10g}"/>', xyz, rpy, color)


def build_urdf(
    params: ParameterSet | None = None, *, l4: float = prob_seed.L4, l6: float = prob_seed.L6
) -> str:
    """The URDF text of the rigid P-Rob (lengths m, masses kg, inertias kg·m², limits rad, rad/s, N·m).

    :param l4, l6: lengths of links 4 and 6 (m), to study their effect; the packaged URDF uses the defaults.
    """
    p = params or prob_seed.default_parameters()
    lim = prob_seed.default_limits()
    inertias = link_inertias(p, l4=l4, l6=l6)
    for name, (m, _, inertia) in inertias.items():
        try:
            check_inertia(m, inertia)
        except ValueError as err:
            raise ValueError(f"{name}: {err}") from err
    L1, L4, L6 = prob_seed.L1, l4, l6
    l2, l3, l5 = p["l2"], p["l3"], p["l5"]
    grey, orange = "grey", "orange"
    shapes = {
        "base_link": _cylinder(_BASE_RADIUS, _BASE_HEIGHT, (0, 0, _BASE_HEIGHT / 2), False, grey),
        "link1": _cylinder(_RADIUS["link1"], L1, (0, 0, L1 / 2), False, orange),
        "link2": _cylinder(_RADIUS["link2"], l2, (l2 / 2, 0, 0), True, grey),
        "link3": _cylinder(_RADIUS["link3"], l3, (l3 / 2, 0, 0), True, orange),
        "link4": _cylinder(_RADIUS["link4"], L4, (0, 0, L4 / 2), False, grey),
        "link5": _cylinder(_RADIUS["link5"], l5, (l5 / 2, 0, 0), True, orange),
        "link6": _cylinder(_RADIUS["link6"], L6, (0, 0, L6 / 2), False, grey),
        "ee_link": _shape(f'<box size="{_fmt([_EE_SIZE] * 3)}"/>', (0, 0, 0), "0 0 0", "dark"),
    }
    # (name, parent, child, origin in the parent frame, axis)
    joints = [
        ("joint1", "base_link", "link1", (0.0, 0.0, 0.0), "0 0 1"),
        ("joint2", "link1", "link2", (0.0, 0.0, L1), "0 -1 0"),
        ("joint3", "link2", "link3", (l2, 0.0, 0.0), "0 -1 0"),
        ("joint4", "link3", "link4", (l3, 0.0, 0.0), "0 0 1"),
        ("joint5", "link4", "link5", (0.0, 0.0, L4), "0 -1 0"),
        ("joint6", "link5", "link6", (l5, 0.0, 0.0), "0 0 1"),
    ]
    out = [
        '<?xml version="1.0"?>\n',
        "<!-- Generated by python -m armbench.envs.robots.build_prob_urdf: do not edit by hand. -->\n",
        "<!-- P-Rob, the rigid arm beside seed 002's closed-form model; see build_prob_urdf.py. -->\n",
        '<robot name="prob">\n',
    ]
    for name, (m, com, inertia) in inertias.items():
        out.append(f'  <link name="{name}">\n')
        out.append(_inertial(m, com, inertia))
        out.append(shapes[name])
        out.append("  </link>\n")
    for i, (name, parent, child, xyz, axis) in enumerate(joints):
        out.append(
            f'  <joint name="{name}" type="revolute">\n'
            f'    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
            f'    <origin xyz="{_fmt(xyz)}" rpy="0 0 0"/>\n    <axis xyz="{axis}"/>\n'
            f'    <limit effort="{lim.torque[i]:.10g}" velocity="{lim.velocity[i]:.10g}" '
            f'lower="{lim.position_low[i]:.10g}" upper="{lim.position_high[i]:.10g}"/>\n  </joint>\n'
        )
    out.append(
        '  <joint name="ee_joint" type="fixed">\n    <parent link="link6"/>\n    <child link="ee_link"/>\n'
        f'    <origin xyz="0 0 {L6:.10g}" rpy="0 0 0"/>\n  </joint>\n'
    )
    out.append("</robot>\n")
    return "".join(out)


def build_yaml() -> str:
    """The text of ``prob.yaml``: rotor inertia (kg·m²), torque limits (N·m), the source of every number."""
    lim = prob_seed.default_limits()
    torque = ", ".join(f"{t:g}" for t in lim.torque)
    return (
        "# Generated by python -m armbench.envs.robots.build_prob_urdf: do not edit by hand.\n"
        "# What prob.urdf cannot hold. Units: kg·m², N·m.\n"
        "robot: prob\n"
        "urdf: prob.urdf\n"
        f"gravity: {prob_seed.default_parameters()['g']:g}  # m/s², along -z of the world\n"
        "rotor_inertia: [0, 0, 0, 0, 0, 0]\n"
        f"torque_limit: [{torque}]\n"
        "sources:\n"
        "  masses_m2_m6: seed 002 Section IV (m2=1, m3=1, m4=1.2, m5=1, m6=0.5 kg)\n"
        "  seed_inertias_I1_I6: seed 002 Section IV (0.015, 0.025, 0.032, 0.015, 0.043, 0.015 kg·m²),"
        " each about the one axis of eqs 3-8\n"
        "  other_inertia_moments: armbench's choice, the smallest the triangle inequality allows"
        " (build_prob_urdf.py docstring)\n"
        "  lengths_l2_l3_l5: seed 002 Section IV (0.2 m each)\n"
        f"  lengths_l1_l4_l6: armbench's choice ({prob_seed.L1:g}, {prob_seed.L4:g}, {prob_seed.L6:g} m);"
        " not in seed 002\n"
        f"  mass_m1: armbench's choice ({prob_seed.M1:g} kg); not in seed 002\n"
        f"  base_mass: total {prob_seed.TOTAL_MASS:g} kg of the P-Rob (seed 002 Section V) minus the links\n"
        "  rotor_inertia: seed 002 has none\n"
        "  torque_limit: armbench's choice (gravity with the 3 kg rated payload of seed 002 Section V, the"
        " seed's disturbance and reference, margin; prob_seed.py docstring)\n"
        "  joint_position_and_velocity_limits: armbench's choice, in prob.urdf (prob_seed.py docstring)\n"
        "  gravity: 9.8 m/s² along -z of the world (seed 002 Section IV)\n"
    )


def main() -> None:
    """Write prob.urdf and prob.yaml next to this file."""
    write_text_atomically(URDF_PATH, build_urdf())
    write_text_atomically(YAML_PATH, build_yaml())
    print(f"wrote {URDF_PATH}\nwrote {YAML_PATH}")


if __name__ == "__main__":
    main()
