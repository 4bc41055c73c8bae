# Default gains of every robot × controller, read by armbench.baselines.make_controller (keyword arguments
# override them). A scalar applies to every joint; a list gives joints 1..6. Units are those of each controller's
# docstring (SI, rad). Every value says where it comes from:
#
#   seed 000  Piltan et al., FPGA-based chattering-free SMC for the PUMA 560 (VHDL gains Kp = 250, Kv = 60)
#   seed 001  Piltan et al., PD/PID computed torque on the PUMA 560 (Tables 3-6; the text's "optimal" rows)
#   seed 002  anti-disturbance integral SMC with a disturbance observer on the P-Rob (Section IV)
#   hand      tuned by hand for armbench (no seed gives them); the rule is in the comment
#
# Hand-tuning rules. m_ref is the diagonal of the nominal inertia matrix M̂(q) at the robot's start pose (kg·m²):
#   puma560, q = 0:       m_ref = [3.93, 6.77, 1.16, 0.20, 0.18, 0.19]
#   prob,    q = 0.5 rad: m_ref = [0.33, 0.74, 0.29, 0.03, 0.073, 0.015]
# Torque-domain gains are scaled by m_ref so each joint gets the same acceleration authority, and bounded so that
# the fastest closed-loop mode stays well inside what the 1 ms zero-order hold supports (P-Rob: the joints 1-4-6
# and 2-3-5 couple strongly, max eig of diag(M) M⁻¹ ≈ 27). Every default set was run for 5 s in both envs with the
# env's default reference (PUMA: 2 s quintic move from q = 0; P-Rob: seed 002's sin(πt) from 0.5 rad), on the
# analytic plant (nominal, link masses ×0.8 and ×1.2) and on the PyBullet plant: no divergence, no action at its
# limit. None was tuned to a seed's printed result.

puma560:
  pd:
    kp: [400.0, 700.0, 120.0, 20.0, 18.0, 20.0]      # hand: m_ref·ω², ω = 10 rad/s
    kv: [80.0, 135.0, 23.0, 4.0, 3.6, 3.9]           # hand: 2ζω·m_ref, ζ = 1
    gravity_compensation: false                      # off by default (the papers' laws have no gravity term)
  pid:
    kp: [400.0, 700.0, 120.0, 20.0, 18.0, 20.0]      # hand: as "pd"
    kv: [80.0, 135.0, 23.0, 4.0, 3.6, 3.9]           # hand: as "pd"
    ki: [1000.0, 1700.0, 290.0, 50.0, 45.0, 48.0]    # hand: m_ref·ω³/4 (Routh bound Kv·Kp/m = 2000·m_ref)
    gravity_compensation: false                      # off by default (the papers' laws have no gravity term)
  ctc-pd:
    kp: 30.0                                         # seed 001 Tables 5-6 row 2 / text: "PD CTC Kp = 30"
    kv: 4.0                                          # seed 001 Tables 5-6 row 2 / text: "Kv = 4"
  ctc-pid:
    kp: 70.0                                         # seed 001 Table 3 row 3 (step PID-CTC, zero RMS/SS error)
    kv: 15.0                                         # seed 001 Table 3 row 3
    ki: 75.0                                         # seed 001 Table 3 row 3 (ramp alternative: 50, 10, 25)
  smc:
    lam: 4.1666666666666667                          # seed 000: λ = Kp/Kv = 250/60 (the FPGA PD block)
    k: [10.0, 20.0, 10.0, 2.5, 2.0, 2.0]             # hand: ≈ 10% of the torque limits; ≥ the 20%-mass gravity error
    surface: pd                                      # seed 000 eq 84 (the FPGA design's surface)
    switching: sign                                  # seed 000 eqs 97, 103
    phi: 0.05                                        # hand (unused with sign)
  smc-cf:
    lam: 4.1666666666666667                          # seed 000: λ = Kp/Kv = 250/60
    ka: [10.0, 20.0, 10.0, 2.5, 2.0, 2.0]            # hand: the "smc" K
    kb: 60.0                                         # seed 000: Kb = Kv = 60 (Kb·S = 250 e + 60 ė)
    surface: pd                                      # seed 000 eqs 124, 126
    switching: sat                                   # seed 000 eq 136: the FPGA's "sgn" is sat(S/φ)
    phi: 0.05                                        # hand: boundary layer, rad/s
  fuzzy-hybrid:
    lam: 5.0                                         # hand
    kd: [40.0, 70.0, 12.0, 2.0, 2.0, 2.0]            # hand: 10·m_ref
    w: [2.0, 3.5, 0.6, 0.1, 0.1, 0.1]                # hand: 0.5·m_ref
    gamma1: [800.0, 1400.0, 240.0, 40.0, 40.0, 40.0] # hand: 200·m_ref
    gamma2: [800.0, 1400.0, 240.0, 40.0, 40.0, 40.0] # hand: 200·m_ref
    gamma3: [800.0, 1400.0, 240.0, 40.0, 40.0, 40.0] # hand: 200·m_ref
    theta_max: [19.5, 37.3, 17.9, 4.8, 4.0, 4.3]     # hand: 0.2 × torque limit (|F| ≤ 0.6 × limit)
    sigma: 0.0                                       # hand: projection only
    switching: sign                                  # seed 003 eq 67
    phi: 0.05                                        # hand (unused with sign)
    q_scale: 1.0                                     # hand: memberships at q = -1, 0, 1 rad
    qd_scale: 1.0                                    # hand: at q̇ = -1, 0, 1 rad/s
    acc_scale: 5.0                                   # hand: at q̈ = -5, 0, 5 rad/s²
    acc_filter: 50.0                                 # hand: q̈ estimate bandwidth, rad/s
    coriolis: measured                               # seed 003 eq 67 as printed
  dob-ismc:
    c: 8.0                                           # seed 002 Section IV: c = diag(8, ...)
    k: 5.0                                           # seed 002: k = diag(5, ...)
    zeta: 6.0                                        # seed 002: ζ (printed ξ) = diag(6, ...)
    mu: 10.0                                         # seed 002: μ = diag(10, ...); acceleration units, robot-free
    switching: sign                                  # seed 002 eq 90
    phi: 0.05                                        # hand (unused with sign)
    omega_o: 20.0                                    # hand: observer bandwidth (X not given by the seed)
    observer_pose: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]    # hand: X = ω_o M̂(0)
    observer: true

prob:
  pd:
    kp: [132.0, 296.0, 116.0, 12.0, 29.2, 6.0]       # hand: m_ref·ω², ω = 20 rad/s (the seed-002 sine moves at
                                                     #   π rad/s; ω = 10 leaves 0.5 rad of lag and sag)
    kv: [13.2, 29.6, 11.6, 1.2, 2.92, 0.6]           # hand: 2ζω·m_ref, ζ = 1
    gravity_compensation: false                      # off by default (the papers' laws have no gravity term)
  pid:
    kp: [132.0, 296.0, 116.0, 12.0, 29.2, 6.0]       # hand: as "pd"
    kv: [13.2, 29.6, 11.6, 1.2, 2.92, 0.6]           # hand: as "pd"
    ki: [660.0, 1480.0, 580.0, 60.0, 146.0, 30.0]    # hand: m_ref·ω³/4
    gravity_compensation: false                      # off by default (the papers' laws have no gravity term)
  ctc-pd:
    kp: 100.0                                        # hand: ω_n = 10 rad/s (seed 001's PUMA gains are too soft
    kv: 20.0                                         #   for the seed 002 sine); hand: ζ = 1
  ctc-pid:
    kp: 100.0                                        # hand: as "ctc-pd"
    kv: 20.0                                         # hand: as "ctc-pd"
    ki: 100.0                                        # hand: Routh bound Kv·Kp = 2000; integral time ≈ 1 s
  smc:
    lam: 5.0                                         # hand
    k: [2.0, 5.0, 3.0, 1.0, 1.0, 0.3]                # hand: ≥ the 20%-mass gravity error and (joint 4) the
                                                     #   seed-vs-URDF gravity error of 0.67 N·m at 0.5 rad
    surface: pd                                      # seed 000 eq 84
    switching: sign                                  # seed 000 eq 97
    phi: 0.5                                         # hand (unused with sign)
  smc-cf:
    lam: 5.0                                         # hand
    ka: [2.0, 5.0, 3.0, 1.0, 1.0, 0.3]               # hand: the "smc" K
    kb: [3.3, 7.4, 2.9, 0.3, 0.73, 0.15]             # hand: 10·m_ref (seed 000's Kb = 60 is for the PUMA)
    surface: pd                                      # seed 000 eq 126
    switching: sat                                   # seed 000 eq 136
    phi: 0.5                                         # hand: wide enough that Ka/φ keeps the 1-4-6 mode sampled
  fuzzy-hybrid:
    lam: 5.0                                         # hand
    kd: [3.3, 7.4, 2.9, 0.3, 0.73, 0.15]             # hand: 10·m_ref
    w: [0.17, 0.37, 0.15, 0.015, 0.037, 0.0075]      # hand: 0.5·m_ref
    gamma1: [66.0, 148.0, 58.0, 6.0, 14.6, 3.0]      # hand: 200·m_ref
    gamma2: [66.0, 148.0, 58.0, 6.0, 14.6, 3.0]      # hand: 200·m_ref
    gamma3: [66.0, 148.0, 58.0, 6.0, 14.6, 3.0]      # hand: 200·m_ref
    theta_max: [6.0, 12.0, 7.0, 2.0, 4.0, 1.0]       # hand: 0.2 × torque limit
    sigma: 0.0                                       # hand: projection only
    switching: sign                                  # seed 003 eq 67
    phi: 0.05                                        # hand (unused with sign)
    q_scale: 1.0                                     # hand
    qd_scale: 1.0                                    # hand
    acc_scale: 5.0                                   # hand
    acc_filter: 50.0                                 # hand
    coriolis: measured                               # seed 003 eq 67 as printed
  dob-ismc:
    c: 8.0                                           # seed 002 Section IV
    k: 5.0                                           # seed 002 Section IV
    zeta: 6.0                                        # seed 002 Section IV (printed ξ)
    mu: 10.0                                         # seed 002 Section IV
    switching: sign                                  # seed 002 eq 90
    phi: 0.05                                        # hand (unused with sign)
    omega_o: 20.0                                    # hand: observer bandwidth (X not given by the seed)
    observer_pose: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]    # hand: X = ω_o M̂(0)
    observer: true
