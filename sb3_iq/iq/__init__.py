"""IQ-Learn: the algorithm (:mod:`.iq_learn`), its objective (:mod:`.losses`), policies and expert buffer."""

from sb3_iq.iq.iq_learn import IQLearn, IQLearnSAC, IQLearnSoftQ
from sb3_iq.iq.policies import CnnSoftQPolicy, MultiInputSoftQPolicy, SoftQPolicy

__all__ = ["CnnSoftQPolicy", "IQLearn", "IQLearnSAC", "IQLearnSoftQ", "MultiInputSoftQPolicy", "SoftQPolicy"]
