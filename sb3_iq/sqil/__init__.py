"""SQIL (Soft Q Imitation Learning) on the same SB3 machinery as IQ-Learn: a baseline with the same ``expert_data=`` API."""

from sb3_iq.sqil.sqil import SQIL, SQILSAC, SQILSoftQ

__all__ = ["SQIL", "SQILSAC", "SQILSoftQ"]
