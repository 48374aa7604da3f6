"""Fixtures of the IRL tests: the algorithm tests' tiny random demos."""

from tests.iq.conftest import cartpole_demos, pendulum_demos

__all__ = ["cartpole_demos", "pendulum_demos"]
