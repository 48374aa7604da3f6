"""IQ-Learn: the shared base (:mod:`.base`), its two variants (:mod:`.soft_q`, :mod:`.sac`), the objective
(:mod:`.losses`), policies and the expert buffer."""

from sb3_iq.iq.base import IQLearn, NonFiniteLossError
from sb3_iq.iq.policies import CnnSoftQPolicy, MultiInputSoftQPolicy, SoftQPolicy
from sb3_iq.iq.sac import IQLearnSAC
from sb3_iq.iq.soft_q import IQLearnSoftQ

__all__ = [
    "CnnSoftQPolicy",
    "IQLearn",
    "IQLearnSAC",
    "IQLearnSoftQ",
    "MultiInputSoftQPolicy",
    "NonFiniteLossError",
    "SoftQPolicy",
]
