"""sb3-iq: IQ-Learn (Inverse soft-Q Learning for Imitation) for Stable-Baselines3."""

import sb3_iq.envs  # noqa: F401  (registers the sb3_iq/ envs with gymnasium)
from sb3_iq.data import ExpertData
from sb3_iq.iq import IQLearn, IQLearnSAC, IQLearnSoftQ
from sb3_iq.irl import RecoveredRewardWrapper
from sb3_iq.paths import expert_data_path
from sb3_iq.sqil import SQIL
from sb3_iq.version import __version__

__all__ = [
    "SQIL",
    "ExpertData",
    "IQLearn",
    "IQLearnSAC",
    "IQLearnSoftQ",
    "RecoveredRewardWrapper",
    "__version__",
    "expert_data_path",
]
