# Profiles of `armbench study --profile NAME` (armbench.experiments.study.plan.load_profile). Every key:
#
#   robots          robots of the study (puma560, prob)
#   scenarios       armbench.core.scenarios names (one place documents them)
#   controllers     the seeds' controllers run with the default gains of baselines/gains.yaml, each handed the
#                   plant's own nominal model (the URDF model on PyBullet); NAME@paper hands it the seed paper's
#                   closed-form model instead (a deliberate model mismatch: on the P-Rob 13-58% off the plant)
#   seeds           evaluation seeds per cell: 100000, 100001, ... (the same for every controller: paired tests)
#   backend         plant of every evaluation episode (pybullet: the URDF plant)
#   control_dt      agent action period, s (baselines run as the env's torque hook at every 1 ms physics step)
#   tuned           gain tuning (armbench.baselines.tuning): which controllers, method, iterations, tuning seeds
#                   (200000, ...; held-out seeds of the tuner's own report 300000, ...), on a tuning scenario
#                   built for the study's task (plan.tuning_scenario)
#   agents          residual agents (base: a controller) and pure RL (base: none), trained by the study; algo
#                   sac | td3 | ppo on the study's plant with the train block's settings, or ppo-batched: PPO on
#                   384 arms of the native batched env (bases pd, pid, ctc-pd, ctc-pid; its own mixture
#                   nominal|constant|uncertainty, the agents profile's ppo-batched budget, the log-relative reward;
#                   docs/agents.md), evaluated on the study's plant like every agent
#   train           scenario the agents train on (a|b|c: a mixture, one part per episode), timesteps, n_envs, agents' profile name, training seed
#   trace_scenarios scenarios whose first seed keeps its time series (tracking / torque / DOB plots)
#   reproduce       seed reproductions in the report: tiny | full | none (or --reproduce PATH to link a run)
#
# quick: sized to finish in <= 20 min on 2 cores including tuning and training (measured: see docs/study.md).

quick:
  robots: [puma560, prob]
  scenarios: [nominal, constant, time-varying, noise40, uncertainty, payload, sensor-noise, realistic]
  controllers: [pd, pid, ctc-pd, ctc-pid, smc, smc-cf, fuzzy-hybrid, dob-ismc, ctc-pd@paper, dob-ismc@paper]
  seeds: 5
  backend: pybullet
  control_dt: 0.01
  tuned:
    controllers: [smc-cf]   # one tuning job per robot: each costs ~4-7 CPU-min (3 s torch rollouts, fwd + bwd)
    method: gd
    iterations: 3
    tune_seeds: 2
    held_out_seeds: 2
  agents:
    - {algo: ppo-batched, base: ctc-pd}   # PPO on 384 batched arms (1.2 M steps); SAC's 15k steps ended as its base
    - {algo: sac, base: none}
  train:
    scenario: nominal|constant|uncertainty|payload|uncertainty+payload   # time-varying, noise40, sensor-noise, realistic held out
    timesteps: 15000
    n_envs: 1
    profile: quick
    seed: 0
  trace_scenarios: [realistic, time-varying]
  reproduce: tiny

full:
  robots: [puma560, prob]
  scenarios: [nominal, constant, time-varying, noise40, uncertainty, payload, sensor-noise, realistic]
  controllers: [pd, pid, ctc-pd, ctc-pid, smc, smc-cf, fuzzy-hybrid, dob-ismc, ctc-pd@paper, ctc-pid@paper,
                fuzzy-hybrid@paper, dob-ismc@paper]
  seeds: 20
  backend: pybullet
  control_dt: 0.01
  tuned:
    controllers: [pd, ctc-pd, ctc-pid, smc, smc-cf]
    method: gd
    iterations: 30
    tune_seeds: 8
    held_out_seeds: 5
  agents:
    - {algo: sac, base: ctc-pd}
    - {algo: sac, base: smc-cf}
    - {algo: sac, base: dob-ismc}
    - {algo: ppo-batched, base: ctc-pd}
    - {algo: sac, base: none}
  train:
    scenario: nominal|constant|uncertainty|payload|uncertainty+payload   # time-varying, noise40, sensor-noise, realistic held out
    timesteps: 200000
    n_envs: 1
    profile: full
    seed: 0
  trace_scenarios: [realistic, time-varying]
  reproduce: full
