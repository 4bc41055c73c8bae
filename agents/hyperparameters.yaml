# Hyperparameters of the residual (and pure) RL agents, per profile × algorithm; read by armbench.agents.config.
#
# "quick": fits about 10 minutes of training on 2 CPU cores (measured on the project machine, PUMA on PyBullet
#   with the ctc-pd base: the env + base step at ~1000 agent steps/s (10 ms control period, 10 physics steps each);
#   an SAC update with [64, 64] nets and batch 256 on one torch thread takes ~5.8 ms). So SAC/TD3 run ~250 agent
#   steps/s with one update every 2 steps on a free core: 40 000 steps ≈ 3 min + periodic evaluation (~0.5 min),
#   one core per training.
# "full": the same algorithms with 10× the budget and wider nets, for the study's final runs.
#
# Every key except the ones listed under "armbench keys" is passed unchanged to the SB3 algorithm's constructor
# (policy_kwargs included). Network sizes stay small on purpose: the actor is exported to an FPGA (issue hdl; the
# arrangement of its layers is in docs/agents.md).
#
# armbench keys (not SB3 arguments):
#   timesteps      the training budget (agent steps, summed over the parallel envs) when --timesteps is not given
#   eval_freq      periodic evaluation every this many agent steps (summed over envs), on agents.EVAL_SEEDS
#   checkpoint_freq  a checkpoint (model, replay buffer, VecNormalize) every this many agent steps
#   norm_reward    VecNormalize also scales rewards (observations are always normalised)
#   action_noise   TD3 only: Gaussian exploration noise σ as a fraction of the action range [-1, 1]
#   torch_threads  torch.set_num_threads in the training process
#   init_output_scale  the actor's output layer starts with its weights × this and a zero bias, so the untrained
#                  residual is ≈ 0 and the agent starts as its base (PPO's action_net already starts at gain 0.01)

quick:
  sac:
    timesteps: 40000          # 133 episodes of 3 s (300 agent steps each)
    eval_freq: 4000           # 10 evaluations over training
    checkpoint_freq: 10000    # 4 checkpoints
    norm_reward: true         # the two robots' error scales differ by 20× (PUMA ~0.05 rad, P-Rob ~0.9 rad)
    torch_threads: 1          # one core per training; the env runs in the same process (n_envs = 1)
    init_output_scale: 0.01   # untrained residual ≈ 0
    learning_rate: 0.001      # high for a short budget; small nets tolerate it
    buffer_size: 40000        # the whole run fits (no sample is forgotten)
    learning_starts: 1500     # 5 episodes of the base alone (action ≈ 0) before the first update
    batch_size: 256
    tau: 0.01                 # target-network Polyak rate, faster than SB3's 0.005 for the short run
    gamma: 0.97               # horizon ~33 steps = 0.33 s: the error responds to a torque within ~0.1 s
    train_freq: 2             # one update every 2 agent steps: halves the CPU per step (the update dominates)
    gradient_steps: 1
    ent_coef: auto_0.01       # entropy coefficient learnt, started low: the residual starts close to the base
    policy_kwargs:
      net_arch: [64, 64]      # actor and critics: 2 hidden layers of 64 ReLU units
      log_std_init: -3.0      # initial exploration σ ≈ 0.05 of the residual bound
  td3:
    timesteps: 40000
    eval_freq: 4000
    checkpoint_freq: 10000
    norm_reward: true
    torch_threads: 1
    init_output_scale: 0.01
    action_noise: 0.1         # Gaussian exploration σ = 0.1 (of the residual bound)
    learning_rate: 0.001
    buffer_size: 40000
    learning_starts: 1500
    batch_size: 256
    tau: 0.01
    gamma: 0.97
    train_freq: 2
    gradient_steps: 1
    policy_delay: 2           # TD3's delayed actor update (SB3 default)
    policy_kwargs:
      net_arch: [64, 64]
  ppo:
    timesteps: 150000         # PPO updates are cheaper per step (batched epochs): 500 episodes in ~4 min
    eval_freq: 15000
    checkpoint_freq: 30000
    norm_reward: true
    torch_threads: 1
    learning_rate: 0.0003
    n_steps: 1500             # 5 episodes per env per rollout
    batch_size: 250
    n_epochs: 10
    gamma: 0.97
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    policy_kwargs:
      net_arch: [64, 64]      # separate actor and critic MLPs of 2 × 64
      activation_fn: relu     # ReLU as in SAC/TD3 (one activation for the FPGA export)
      log_std_init: -2.0      # initial Gaussian σ ≈ 0.14 of the residual bound

full:
  sac:
    timesteps: 600000
    eval_freq: 30000
    checkpoint_freq: 50000
    norm_reward: true
    torch_threads: 2
    init_output_scale: 0.01
    learning_rate: 0.0003     # SB3's default
    buffer_size: 600000
    learning_starts: 3000
    batch_size: 256
    tau: 0.005                # SB3's default
    gamma: 0.98
    train_freq: 1
    gradient_steps: 1
    ent_coef: auto_0.01
    policy_kwargs:
      net_arch: [128, 128]
      log_std_init: -3.0
  td3:
    timesteps: 600000
    eval_freq: 30000
    checkpoint_freq: 50000
    norm_reward: true
    torch_threads: 2
    init_output_scale: 0.01
    action_noise: 0.1
    learning_rate: 0.0003
    buffer_size: 600000
    learning_starts: 3000
    batch_size: 256
    tau: 0.005
    gamma: 0.98
    train_freq: 1
    gradient_steps: 1
    policy_delay: 2
    policy_kwargs:
      net_arch: [128, 128]
  ppo:
    timesteps: 1500000
    eval_freq: 60000
    checkpoint_freq: 150000
    norm_reward: true
    torch_threads: 2
    learning_rate: 0.0003
    n_steps: 3000
    batch_size: 500
    n_epochs: 10
    gamma: 0.98
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    policy_kwargs:
      net_arch: [128, 128]
      activation_fn: relu
      log_std_init: -2.0
