"""One fast statistical check that IQLearn imitates: offline CartPole from the shipped DQN expert's demos."""

from __future__ import annotations

import gymnasium as gym
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_iq import ExpertData, IQLearn
from sb3_iq.paths import REPO_ROOT


def test_offline_cartpole_imitates_the_expert():
    demos = ExpertData.load(REPO_ROOT / "expert_data" / "CartPole-v1.npz", n_trajectories=5, subsample=5, seed=0)
    model = IQLearn("MlpPolicy", None, expert_data=demos, online=False, seed=0)
    model.learn(3000)
    env = Monitor(gym.make("CartPole-v1"))
    env.reset(seed=123)
    mean_return, _ = evaluate_policy(model, env, n_eval_episodes=10, deterministic=True)
    # A random policy scores about 22 and the expert 500.
    assert mean_return >= 400, mean_return
