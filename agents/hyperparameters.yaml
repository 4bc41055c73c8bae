# Hyperparameters of the residual (and pure) RL agents, per profile × algorithm; read by armbench.agents.config.
#
# "quick": fits a few minutes of training on one free CPU core (measured on the project machine, PUMA on PyBullet
#   with the ctc-pd base: the env + base step at ~1000 agent steps/s on a free core (10 ms control period, 10
#   physics steps each); an SAC update with [64, 64] nets and batch 256 on one torch thread takes ~5.8 ms). So
#   SAC/TD3 run ~250 agent steps/s with one update every 2 steps: 40 000 steps ≈ 3 min + the periodic selection
#   evaluations (11 episodes each), one core per training. A shared machine is several times slower.
# "full": the same algorithms with 10× the budget and wider nets, for the study's final runs.
# "ppo-batched" (in each profile): PPO on the native batched env (--backend batched, --n-envs arms in one
#   process): short rollouts per arm over many arms; no SAC/TD3 table (their one update per vector step would not
#   use the arms).
#
# Every key except the ones listed under "armbench keys" is passed unchanged to the SB3 algorithm's constructor
# (policy_kwargs included). Network sizes stay small on purpose: the actor is exported to an FPGA (the
# arrangement of its layers is in docs/agents.md).
#
# The discount: at the 10 ms agent period γ = 0.99 weighs the next ~100 steps (1 s; Silver et al.'s γ = 1 − 1/T
# for T = 100) and γ = 0.995 the next 2 s, about the time ctc-pd's error takes to settle after the PUMA's move;
# the quick profile takes the shorter horizon (lower-variance targets for the short budget), the full one the
# longer.
#
# armbench keys (not SB3 arguments):
#   timesteps      the training budget (agent steps, summed over the parallel envs) when --timesteps is not given
#   eval_freq      the selection evaluation every this many agent steps (summed over envs): the candidate and its
#                  base on agents.AGENT_EVAL_SEEDS (each seed on the scenario the training mixture draws for it) and
#                  on nominal; best_model.zip is replaced only by a candidate better than the best so far that is
#                  not worse than its base on nominal (docs/agents.md)
#   checkpoint_freq  a checkpoint (model, replay buffer, VecNormalize) every this many agent steps
#   norm_reward    VecNormalize also scales rewards by a running estimate of the return's spread (off by default:
#                  the log reward is already O(1) per step, and the running estimate would be set by the warm-up)
#   action_noise   TD3 only: Gaussian exploration noise σ as a fraction of the action range [-1, 1]
#   torch_threads  torch.set_num_threads in the training process
#   init_output_scale  the actor's output layer starts with its weights × this and a zero bias; 0 (default): the
#                  untrained deterministic action is exactly 0, so the untrained agent is exactly its base
#   init_log_std   the initial log σ of the Gaussian before the tanh (SAC: the bias of the log-std head, whose
#                  weights start at 0; PPO: its log-std parameter); TD3 has none (action_noise)
#   target_log_std SAC only: the entropy target is set to that of a Gaussian with this log σ on every action
#                  (k · (½ log(2πe) + target_log_std)); null: SB3's default −k (σ ≈ 0.09)
#   warmup         SAC/TD3: what acts for the first learning_starts steps: "policy" (the untrained policy with its
#                  exploration noise, i.e. the base plus a small residual) or "random" (SB3's uniform actions)
#   critic_burn_in SAC/TD3: the first this many gradient steps update the critics only (the actor's and the
#                  entropy coefficient's learning rates are 0), so the actor starts learning on a fitted critic

quick:
  sac:
    timesteps: 40000          # 133 episodes of 3 s (300 agent steps each)
    eval_freq: 4000           # 10 selection evaluations over training
    checkpoint_freq: 10000    # 4 checkpoints
    norm_reward: false
    torch_threads: 1          # one core per training; the env runs in the same process (n_envs = 1)
    init_output_scale: 0.0    # untrained residual exactly 0
    init_log_std: -3.0        # initial exploration σ ≈ 0.05 of the residual bound
    target_log_std: -3.0      # keep σ ≈ 0.05 (the auto entropy coefficient holds the entropy there)
    warmup: policy            # the first learning_starts steps: the base plus a σ ≈ 0.05 residual
    critic_burn_in: 2000      # 2000 critic updates (4000 steps at train_freq 2) before the actor moves
    learning_rate: 0.001      # high for a short budget; small nets tolerate it
    buffer_size: 40000        # the whole run fits (no sample is forgotten)
    learning_starts: 1500     # 5 episodes of warm-up before the first update
    batch_size: 256
    tau: 0.01                 # target-network Polyak rate, faster than SB3's 0.005 for the short run
    gamma: 0.99               # horizon ~100 steps = 1 s (see the top of the file)
    train_freq: 2             # one update every 2 agent steps: halves the CPU per step (the update dominates)
    gradient_steps: 1
    ent_coef: auto_0.01       # entropy coefficient learnt (towards target_log_std), started low
    policy_kwargs:
      net_arch: [64, 64]      # actor and critics: 2 hidden layers of 64 ReLU units
  td3:
    timesteps: 40000
    eval_freq: 4000
    checkpoint_freq: 10000
    norm_reward: false
    torch_threads: 1
    init_output_scale: 0.0
    warmup: policy
    critic_burn_in: 2000
    action_noise: 0.05        # Gaussian exploration σ = 0.05 (of the residual bound)
    learning_rate: 0.001
    buffer_size: 40000
    learning_starts: 1500
    batch_size: 256
    tau: 0.01
    gamma: 0.99
    train_freq: 2
    gradient_steps: 1
    policy_delay: 2           # TD3's delayed actor update (SB3 default)
    policy_kwargs:
      net_arch: [64, 64]
  ppo:
    timesteps: 150000         # PPO updates are cheaper per step (batched epochs): 500 episodes
    eval_freq: 15000
    checkpoint_freq: 30000
    norm_reward: false
    torch_threads: 1
    init_output_scale: 0.0    # action_net weights and bias 0: the mean action is exactly 0
    init_log_std: -3.0        # initial Gaussian σ ≈ 0.05 of the residual bound
    learning_rate: 0.0003
    n_steps: 1500             # 5 episodes per env per rollout
    batch_size: 250
    n_epochs: 10
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    policy_kwargs:
      net_arch: [64, 64]      # separate actor and critic MLPs of 2 × 64
      activation_fn: relu     # ReLU as in SAC/TD3 (one activation for the FPGA export)
  ppo-batched:                # --backend batched: n_envs arms (e.g. 256) of the batched plant in one process
    timesteps: 1200000        # ~5 min at ~4,400 agent steps/s on 256 arms (PPO's updates dominate)
    eval_freq: 200000
    checkpoint_freq: 400000
    norm_reward: false
    torch_threads: 1
    init_output_scale: 0.0
    init_log_std: -3.0
    learning_rate: 0.0003
    n_steps: 16               # per arm: 4096 steps per rollout on 256 arms, staggered over the episode
    batch_size: 1024
    n_epochs: 10
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    policy_kwargs:
      net_arch: [64, 64]
      activation_fn: relu

full:
  sac:
    timesteps: 600000
    eval_freq: 30000
    checkpoint_freq: 50000
    norm_reward: false
    torch_threads: 2
    init_output_scale: 0.0
    init_log_std: -3.0
    target_log_std: -3.0
    warmup: policy
    critic_burn_in: 10000
    learning_rate: 0.0003     # SB3's default
    buffer_size: 600000
    learning_starts: 3000
    batch_size: 256
    tau: 0.005                # SB3's default
    gamma: 0.995              # horizon ~2 s (see the top of the file)
    train_freq: 1
    gradient_steps: 1
    ent_coef: auto_0.01
    policy_kwargs:
      net_arch: [128, 128]
  td3:
    timesteps: 600000
    eval_freq: 30000
    checkpoint_freq: 50000
    norm_reward: false
    torch_threads: 2
    init_output_scale: 0.0
    warmup: policy
    critic_burn_in: 10000
    action_noise: 0.05
    learning_rate: 0.0003
    buffer_size: 600000
    learning_starts: 3000
    batch_size: 256
    tau: 0.005
    gamma: 0.995
    train_freq: 1
    gradient_steps: 1
    policy_delay: 2
    policy_kwargs:
      net_arch: [128, 128]
  ppo:
    timesteps: 1500000
    eval_freq: 60000
    checkpoint_freq: 150000
    norm_reward: false
    torch_threads: 2
    init_output_scale: 0.0
    init_log_std: -3.0
    learning_rate: 0.0003
    n_steps: 3000
    batch_size: 500
    n_epochs: 10
    gamma: 0.995
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    policy_kwargs:
      net_arch: [128, 128]
      activation_fn: relu
  ppo-batched:
    timesteps: 12000000
    eval_freq: 1000000
    checkpoint_freq: 2000000
    norm_reward: false
    torch_threads: 2
    init_output_scale: 0.0
    init_log_std: -3.0
    learning_rate: 0.0003
    n_steps: 32
    batch_size: 2048
    n_epochs: 10
    gamma: 0.995
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    policy_kwargs:
      net_arch: [128, 128]
      activation_fn: relu
