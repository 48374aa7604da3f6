# RL Zoo's SAC MuJoCo settings (rl_zoo3/hyperparams/sac.yml, `*-v4` entries: `mujoco-defaults`),
# copied to the `-v5` ids that gymnasium 1.x ships. RL Zoo has no `-v5` entries and falls back to
# `default` for them. Only the ids change; the values are the Zoo's.
HalfCheetah-v5: &mujoco-defaults
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  learning_starts: 10000

Ant-v5:
  <<: *mujoco-defaults

Hopper-v5:
  <<: *mujoco-defaults

Walker2d-v5:
  <<: *mujoco-defaults

Humanoid-v5:
  <<: *mujoco-defaults
  n_timesteps: !!float 2e6

# Not in RL Zoo's sac.yml (neither -v4 nor -v5): SAC's defaults with a shorter budget, ample for this task.
InvertedDoublePendulum-v5:
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  learning_starts: 10000

# Not in RL Zoo's sac.yml: SAC's defaults with a short budget (episodes are 50 steps long).
Reacher-v5:
  n_timesteps: !!float 5e4
  policy: 'MlpPolicy'
  learning_starts: 1000

# Not in RL Zoo's sac.yml either: SAC's defaults with a short budget; SAC balances this pole within it.
InvertedPendulum-v5:
  n_timesteps: !!float 2e4
  policy: 'MlpPolicy'
  learning_starts: 1000

# Not in RL Zoo's sac.yml: SAC's MuJoCo settings with a budget that fits a working session on this machine (episodes
# are 100 steps long; the arm pushes the object to a fixed goal).
Pusher-v5:
  n_timesteps: !!float 2e5
  policy: 'MlpPolicy'
  learning_starts: 10000
