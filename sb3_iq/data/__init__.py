"""Expert demonstrations: the :class:`ExpertData` container (:mod:`sb3_iq.data.types`), its file formats
(:mod:`sb3_iq.data.io`) and recording from Stable-Baselines3 models (:mod:`sb3_iq.data.collect`, imported on
first use so that ``import sb3_iq.data`` does not pull in torch)."""

from sb3_iq.data.types import ExpertData

__all__ = ["ExpertData"]
