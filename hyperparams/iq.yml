# IQ-Learn (sb3_iq.IQLearn) hyperparameters in RL Zoo's format, read by
#   python -m sb3_iq.zoo train --algo iq --env ENV_ID
# when no --conf-file is given. Every key is an IQLearn argument or one of RL Zoo's own (n_timesteps, policy,
# normalize, n_envs, env_wrapper, frame_stack, ...); any of them can be overridden from the command line,
# e.g. -params expert_data:"'my_demos.npz'" n_expert_trajectories:5 expert_subsample:1
#
# - expert_data: the demonstrations. A relative path is looked up from the working directory, then from the
#   repository root, so the shipped expert_data/<env_id>.npz files resolve from anywhere.
# - n_expert_trajectories: how many whole trajectories of the file are used (chosen by the run's seed;
#   null: all); expert_subsample: keep every k-th transition of each; expert_subsample_jitter: keep one
#   drawn at random in each window of k instead (same count, not phase-locked to a cycling expert).
# - online: False learns from the demonstrations alone; n_timesteps (and --eval-freq, --save-freq) then
#   count gradient steps and the env is only used for evaluation.
#
# Values follow the paper's reported settings (Garg et al. 2021, Appendix D), changed where the benchmarks
# showed better (Pendulum: actor learning rate 3e-4, 2 gradient steps per env step; offline tasks: jittered
# subsampling; CartPole: a centred expert and 7 demos; Acrobot and LunarLander: gamma 0; Acrobot: temperature 0.1). Measured results: docs/benchmarks.md.

# ---------------------------------------------------------------------------------------------------------
# Discrete actions, offline: soft-Q learning, the paper's subsampling, value term "expert", and (IQLearn's offline
# defaults) a soft target network, tau 0.005 every update, and weight decay 1e-4, which the authors do not use.
# ---------------------------------------------------------------------------------------------------------
CartPole-v1: &discrete-offline
  n_timesteps: !!float 2e4  # gradient steps
  policy: 'MlpPolicy'
  online: False
  # RL Zoo's PPO expert, sampled from its stochastic policy: it balances at the track centre, where every episode
  # starts. The DQN expert (expert_data/CartPole-v1.npz) parks the cart at x = -0.41 and imitation of it fails
  # from the reset states on some seeds.
  expert_data: expert_data/CartPole-v1_ppo.npz
  # 7 demos, a count of the paper's Fig. 2 (1 / 3 / 7 / 10 / 15). With one demo every 20th step (25
  # transitions) the final policy depends on which demo a seed draws: see docs/benchmarks.md for 1, 3 and 10 demos
  # of a second, independently trained expert beside behavioural cloning on the same demos.
  n_expert_trajectories: 7
  expert_subsample: 20
  # One transition drawn at random in each window rather than the first: once balanced, an expert's actions can
  # cycle with a short period, and a fixed stride of 20 then sees one phase of the cycle only.
  expert_subsample_jitter: True
  learning_rate: !!float 1e-4
  batch_size: 32
  ent_coef: 0.01
  # IQLearn's offline defaults, written out. Without a target network the chi^2 term's gradient flows through
  # V(s'), and offline CartPole from one demo reached 457-500 on 4 seeds of 5 and ended at a random policy's return on all 5;
  # without weight decay the Q-values keep growing once the demo actions are fitted (offline LunarLander from one
  # demo fell from about 250 to below 0 on 2 seeds of 5). docs/benchmarks.md has both.
  use_target_network: True
  tau: 0.005
  target_update_interval: 1
  weight_decay: !!float 1e-4
  policy_kwargs: "dict(net_arch=[64, 64])"

Acrobot-v1:
  <<: *discrete-offline
  n_timesteps: !!float 5e4
  expert_data: expert_data/Acrobot-v1.npz
  n_expert_trajectories: 1
  expert_subsample: 5
  # gamma 0: no V(s') in the objective. With every 5th step kept, each s' is a state the demos never act in, and the
  # soft TD term towards its unanchored value cost about 20 in return on the tuning demos (one demo, seeds 0-4: -96.4
  # with gamma 0, -115.3 with 0.99, behavioural cloning -94.8). The recovered reward is then Q(s, a) itself.
  gamma: 0.0
  # With gamma 0 the temperature only sets how sharp softmax(Q / ent_coef) is; on the same tuning demos 0.1 gave
  # -94.5, 1.0 -94.7 and 0.01 -96.4: the best of the three, by a margin within the seeds' spread.
  ent_coef: 0.1

LunarLander-v3:
  <<: *discrete-offline
  n_timesteps: !!float 1e5  # the authors train 1e6 steps
  expert_data: expert_data/LunarLander-v3.npz
  n_expert_trajectories: 1
  expert_subsample: 5
  # gamma 0, as for Acrobot and for the same reason: on the tuning demos (one demo, seeds 0-4) 199.0 against 174.6
  # with gamma 0.99.
  gamma: 0.0

# ---------------------------------------------------------------------------------------------------------
# Discrete actions, online: soft-Q learning with the agent's own transitions (value term "mixture", chi^2
# on expert and agent samples, hard target copies every 4 updates, a learned value of the absorbing state after a
# termination and LS-IQ's bootstrap clip, target_clip "auto": IQLearn's online defaults).
# ---------------------------------------------------------------------------------------------------------
MountainCar-v0:
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  online: True
  expert_data: expert_data/MountainCar-v0.npz
  n_expert_trajectories: 1
  expert_subsample: 1
  learning_rate: !!float 1e-4
  batch_size: 32
  ent_coef: 0.01
  buffer_size: 50000
  learning_starts: 1000
  policy_kwargs: "dict(net_arch=[64, 64])"

# ---------------------------------------------------------------------------------------------------------
# Continuous actions, online: SAC-style actor-critic, one critic with a soft-updated target and a learned value of the
# absorbing state after a termination (IQLearn's online defaults; Pendulum never terminates, so it is unaffected).
# ---------------------------------------------------------------------------------------------------------
Pendulum-v1:
  n_timesteps: !!float 2e4
  policy: 'MlpPolicy'
  online: True
  expert_data: expert_data/Pendulum-v1.npz
  n_expert_trajectories: 3
  expert_subsample: 1
  learning_rate: !!float 3e-4
  actor_learning_rate: !!float 3e-4  # 3e-5 (the MuJoCo value) left Pendulum at a random return after 2e4 steps
  # Two updates per env step: over seeds 0-2 the final return was -206.5 +- 24.1 (worst -240.5) against -225.2 +- 50.9
  # (worst -293.0) with one, on the tuning demos; twice the compute per env step.
  gradient_steps: 2
  batch_size: 256
  ent_coef: 0.01
  tau: 0.005
  learning_starts: 1000
  # Act (and collect) with a Polyak average of the actor over about its last 5000 updates: the evaluations swing from
  # one to the next until the end. On the tuning demos (seeds 0-2) mean normalised final 0.931 against 0.913 without;
  # 1e-3 let one seed collapse in its last updates (0.04). Results of both demo sets: docs/benchmarks.md.
  averaged_policy_tau: !!float 2e-4
  policy_kwargs: "dict(net_arch=[256, 256])"

# MuJoCo: one demonstration, 5e5 env steps. value_term "v0" (the demonstrations' initial states) for
# Hopper, Walker2d and Humanoid, "mixture" for HalfCheetah and Ant. The authors' code computes its "v0" over the
# expert batch's states ("v0_expert" here); on Hopper (seed 0) that gave 1498 against 1699 with "v0", so "v0"
# stays. Measured results of these entries: docs/benchmarks.md.
Hopper-v5: &mujoco
  n_timesteps: !!float 5e5
  policy: 'MlpPolicy'
  online: True
  # SAC expert of return 3277 (expert_data/Hopper-v5.npz, 1924, is the weaker first one; the settings above were
  # chosen on it)
  expert_data: expert_data/Hopper-v5_sac-s1.npz
  n_expert_trajectories: 1
  expert_subsample: 1
  learning_rate: !!float 3e-4
  actor_learning_rate: !!float 3e-5
  batch_size: 256
  ent_coef: 0.01
  tau: 0.005
  value_term: v0
  learning_starts: 10000  # RL Zoo's SAC warm-up on MuJoCo
  policy_kwargs: "dict(net_arch=[256, 256])"

Walker2d-v5:
  <<: *mujoco
  expert_data: expert_data/Walker2d-v5.npz

Humanoid-v5:
  <<: *mujoco
  # Not shipped (no Humanoid-v5 expert trained here): record your own, as for Ant-v5 below.
  expert_data: expert_data/Humanoid-v5.npz
  ent_coef: 0.3

HalfCheetah-v5:
  <<: *mujoco
  expert_data: expert_data/HalfCheetah-v5.npz
  value_term: mixture

Ant-v5:
  <<: *mujoco
  # SAC after RL Zoo's 1M steps, 25 deterministic episodes averaging 4879 +- 1186 (4 of them end in a fall; the
  # paper's expert: 4700). No imitation run has used it yet; see expert_data/README.md.
  expert_data: expert_data/Ant-v5.npz
  ent_coef: !!float 1e-3
  value_term: mixture

# ---------------------------------------------------------------------------------------------------------
# Atari (the *NoFrameskip-v4 ids): RL Zoo's Atari preprocessing and 4 stacked frames, as the Zoo's
# dqn.yml, online soft-Q on the Nature-DQN CNN (the authors' Pong settings). No Atari demonstrations are
# shipped: record some (python -m sb3_iq.zoo record-expert ...) from an agent trained with the same
# preprocessing and pass them with -params expert_data:"'expert_data/PongNoFrameskip-v4.npz'".
# ---------------------------------------------------------------------------------------------------------
atari:
  env_wrapper:
    - stable_baselines3.common.atari_wrappers.AtariWrapper
  frame_stack: 4
  policy: 'CnnPolicy'
  n_timesteps: !!float 1e6
  online: True
  expert_data: expert_data/atari.npz  # user-provided: not shipped
  n_expert_trajectories: null  # all of them (the authors used 20 on Pong)
  expert_subsample: 1
  learning_rate: !!float 1e-4
  batch_size: 64
  ent_coef: 0.01
  buffer_size: 100000
  learning_starts: 5000
  target_update_interval: 1000
  optimize_memory_usage: False
