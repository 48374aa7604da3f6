"""Small environments of the paper's appendix, registered with gymnasium under the ``sb3_iq/`` namespace on import.

- ``sb3_iq/LoopMDP-v0``: the Loop MDP of Appendix E.1 (:class:`~sb3_iq.envs.loop_mdp.LoopMDP`);
- ``sb3_iq/GridWorld-v0``: a grid world with a known reward, for tabular IQ-Learn against MaxEnt IRL (Appendix D.3);
- ``sb3_iq/PointMaze-v0``: a 2D point mass, a goal and a barrier (Fig. 5's state-only reward map);
- ``sb3_iq/LunarLanderShifted-v0``: LunarLander starting near the top-left corner (Appendix F.1.1).
"""

from __future__ import annotations

import gymnasium as gym

ENV_IDS = ("sb3_iq/LoopMDP-v0", "sb3_iq/GridWorld-v0", "sb3_iq/PointMaze-v0", "sb3_iq/LunarLanderShifted-v0")


def register_envs() -> None:
    """Register the envs with gymnasium (idempotent)."""
    if "sb3_iq/LoopMDP-v0" in gym.registry:
        return
    # The small MDPs also count their own steps (for use without gym.make) and truncate where their TimeLimit does.
    gym.register("sb3_iq/LoopMDP-v0", entry_point="sb3_iq.envs.loop_mdp:LoopMDP", max_episode_steps=100)
    gym.register("sb3_iq/GridWorld-v0", entry_point="sb3_iq.envs.grid_world:GridWorld", max_episode_steps=30)
    gym.register("sb3_iq/PointMaze-v0", entry_point="sb3_iq.envs.point_maze:PointMaze", max_episode_steps=60)
    gym.register(
        "sb3_iq/LunarLanderShifted-v0",
        entry_point="sb3_iq.envs.lunar_lander_shifted:LunarLanderShifted",
        max_episode_steps=1000,
    )


register_envs()

__all__ = ["ENV_IDS", "register_envs"]
