"""IQ-Learn as inverse RL: its recovered reward as an env reward, and how well it tracks the true one."""

from sb3_iq.irl.correlation import episode_sums, reward_correlation
from sb3_iq.irl.wrappers import RecoveredRewardWrapper

__all__ = ["RecoveredRewardWrapper", "episode_sums", "reward_correlation"]
