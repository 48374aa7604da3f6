"""Fixtures of the algorithm's tests."""

import pytest

from sb3_iq import ExpertData
from tests.iq.demos import make_env, random_demos


@pytest.fixture(scope="session")
def cartpole_demos() -> ExpertData:
    return random_demos(make_env("mlp", True))


@pytest.fixture(scope="session")
def pendulum_demos() -> ExpertData:
    return random_demos(make_env("mlp", False))
