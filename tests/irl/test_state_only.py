"""State-only imitation (Eq. 16): demos without actions, online only, and a reward of (s, s')."""

from __future__ import annotations

import dataclasses
import types

import gymnasium as gym
import numpy as np
import pytest
import torch as th

from sb3_iq import ExpertData, IQLearn
from sb3_iq.iq.inverse_dynamics import check_observation_space

TINY = dict(net_arch=[16, 16])


def tiny_state_only_model(env_id: str, states: ExpertData, expert_term: str, **kwargs) -> IQLearn:
    """A small online model on state-only demos, with the given form of the expert term."""
    settings = dict(batch_size=8, learning_starts=20, policy_kwargs=TINY, seed=0, state_only_expert_term=expert_term)
    return IQLearn("MlpPolicy", env_id, expert_data=states, **{**settings, **kwargs})


def test_demos_without_actions_load_and_say_so(cartpole_demos, tmp_path):
    states = cartpole_demos.without_actions()
    assert not states.has_actions and states.acts is None and states.act_shape is None
    assert cartpole_demos.has_actions
    states.save(tmp_path / "states.npz")
    assert "acts" not in np.load(tmp_path / "states.npz").files
    loaded = ExpertData.load(tmp_path / "states.npz")
    assert not loaded.has_actions and len(loaded) == len(cartpole_demos)
    np.testing.assert_array_equal(loaded.obs, cartpole_demos.obs)
    built = ExpertData.from_transitions(states.obs, None, states.next_obs, states.terminated, states.truncated)
    assert not built.has_actions
    with pytest.raises(ValueError, match="needs actions"):
        states.to_authors_dict()


@pytest.mark.parametrize("env_id, demos_name", [("CartPole-v1", "cartpole_demos"), ("Pendulum-v1", "pendulum_demos")])
def test_state_only_trains_online_and_recovers_rewards_of_states(env_id, demos_name, request):
    demos = request.getfixturevalue(demos_name)
    states = demos.without_actions()
    model = IQLearn(
        "MlpPolicy", env_id, expert_data=states, batch_size=8, learning_starts=20, buffer_size=500, policy_kwargs=TINY, seed=0
    )
    assert model.state_only
    model.learn(80)
    assert np.isfinite(model.logger.name_to_value["train/loss"])
    rewards = model.recover_reward(states.obs[:5], None, states.next_obs[:5], states.terminated[:5])
    assert rewards.shape == (5,) and np.isfinite(rewards).all()


def test_state_only_offline_is_refused(cartpole_demos):
    with pytest.raises(ValueError, match=r"state-only imitation .* is online only"):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos.without_actions(), online=False)
    # refused demos given to a model leave its demos as they were
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, online=False, policy_kwargs=TINY)
    buffer = model.expert_buffer
    with pytest.raises(ValueError, match=r"state-only imitation .* is online only"):
        model.set_expert_data(cartpole_demos.without_actions())
    assert not model.state_only and model.expert_buffer is buffer and model.expert_data is cartpole_demos


@pytest.mark.parametrize("env_id, demos_name", [("CartPole-v1", "cartpole_demos"), ("Pendulum-v1", "pendulum_demos")])
def test_state_only_with_the_expert_value_term_is_refused(env_id, demos_name, request):
    # Over the expert's states with the policy's actions, expert term + value term is the policy's entropy alone.
    states = request.getfixturevalue(demos_name).without_actions()
    with pytest.raises(ValueError, match=r"value_term='expert' with state-only demos .* leaves nothing to imitate"):
        IQLearn("MlpPolicy", env_id, expert_data=states, value_term="expert")
    for value_term in ("mixture", "v0", "v0_expert"):
        assert IQLearn("MlpPolicy", env_id, expert_data=states, value_term=value_term).state_only


def test_the_expert_term_takes_the_policys_actions(cartpole_demos):
    # With the expert's actions replaced by garbage, a state-only model's loss must not change: it never reads them.
    states = cartpole_demos.without_actions()
    flipped = dataclasses.replace(cartpole_demos, acts=1 - np.asarray(cartpole_demos.acts)).without_actions()
    losses = []
    for data in (states, flipped):
        model = IQLearn(
            "MlpPolicy", "CartPole-v1", expert_data=data, batch_size=8, learning_starts=20, policy_kwargs=TINY, seed=0
        )
        model.learn(40)
        losses.append(model.logger.name_to_value["train/loss"])
    assert losses[0] == losses[1]


def test_the_exact_expert_term_trains_saves_and_differs_from_the_sampled_one(cartpole_demos, tmp_path):
    states = cartpole_demos.without_actions()
    losses = {}
    for expert_term in ("sample", "expectation"):
        model = tiny_state_only_model("CartPole-v1", states, expert_term)
        model.learn(40)
        losses[expert_term] = model.logger.name_to_value["train/loss"]
        assert np.isfinite(losses[expert_term])
    assert losses["sample"] != losses["expectation"]  # the option reaches the objective
    model.save(tmp_path / "exact.zip")
    assert IQLearn.load(tmp_path / "exact.zip").state_only_expert_term == "expectation"


def test_the_exact_expert_term_is_refused_where_it_has_no_use_or_no_closed_form(cartpole_demos, pendulum_demos):
    states = cartpole_demos.without_actions()
    with pytest.raises(ValueError, match="must be 'auto', 'sample', 'expectation' or 'inverse_dynamics', got 'exact'"):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=states, state_only_expert_term="exact")
    with pytest.raises(ValueError, match="with Box actions the expert term takes one action from the actor"):
        IQLearn("MlpPolicy", "Pendulum-v1", expert_data=pendulum_demos.without_actions(), state_only_expert_term="expectation")
    with pytest.raises(ValueError, match="closed form for divergence 'chi2' or 'tv' only, got divergence='js'"):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=states, divergence="js", state_only_expert_term="expectation")
    with pytest.raises(ValueError, match=r"these demos have actions \('acts'\)"):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, state_only_expert_term="expectation")
    assert IQLearn("MlpPolicy", "CartPole-v1", expert_data=states, divergence="tv", state_only_expert_term="expectation")


@pytest.mark.parametrize("env_id, demos_name", [("CartPole-v1", "cartpole_demos"), ("Pendulum-v1", "pendulum_demos")])
def test_inverse_dynamics_labels_train_save_and_reload(env_id, demos_name, request, tmp_path):
    states = request.getfixturevalue(demos_name).without_actions()
    losses = {}
    for expert_term in ("sample", "inverse_dynamics"):
        model = tiny_state_only_model(env_id, states, expert_term)
        model.learn(60)
        losses[expert_term] = model.logger.name_to_value["train/loss"]
    assert losses["sample"] != losses["inverse_dynamics"]  # the labels reach the objective
    logged = model.logger.name_to_value
    assert np.isfinite(logged["train/inverse_dynamics_loss"])
    assert ("train/inverse_dynamics_accuracy" in logged) == (env_id == "CartPole-v1")
    assert model.inverse_dynamics is not None
    layers = [layer for layer in model.inverse_dynamics.net if isinstance(layer, th.nn.Linear)]
    assert [layer.out_features for layer in layers[:-1]] == TINY["net_arch"]  # the critic's hidden sizes
    model.save(tmp_path / "idm.zip")
    loaded = IQLearn.load(tmp_path / "idm.zip")
    assert loaded.state_only_expert_term == "inverse_dynamics" and loaded.inverse_dynamics is not None
    for saved, restored in zip(model.inverse_dynamics.parameters(), loaded.inverse_dynamics.parameters(), strict=True):
        np.testing.assert_array_equal(saved.detach().numpy(), restored.detach().numpy())
    assert loaded.inverse_dynamics_optimizer.state_dict()["state"]  # Adam's moments came back too


def test_inverse_dynamics_labels_only_the_expert_rows_and_learns_from_the_agents(cartpole_demos):
    def trained_model() -> IQLearn:
        model = tiny_state_only_model("CartPole-v1", cartpole_demos.without_actions(), "inverse_dynamics", batch_size=32)
        model.learn(40)
        return model

    model = trained_model()
    batch = model._sample_batch(8)  # 8 expert rows, then 8 of the agent's
    before = [p.detach().clone() for p in model.inverse_dynamics.parameters()]
    labelled, terms = model._label_expert_actions(batch)
    np.testing.assert_array_equal(labelled.actions[8:].numpy(), batch.actions[8:].numpy())
    expected = model.inverse_dynamics.label(batch.observations[:8], batch.next_observations[:8])
    np.testing.assert_array_equal(labelled.actions[:8].numpy(), expected.numpy())
    assert set(terms) == {"inverse_dynamics_loss", "inverse_dynamics_accuracy"}
    assert any(not th.equal(a, b) for a, b in zip(before, model.inverse_dynamics.parameters(), strict=True))
    # The model's step reads the agent's rows alone: garbage in the expert rows gives the same loss (same seed, same
    # state) and the same parameters after the step.
    twin = trained_model()
    garbage = batch._replace(observations=th.cat([th.full_like(batch.observations[:8], 1e3), batch.observations[8:]]))
    _, twin_terms = twin._label_expert_actions(garbage)
    assert th.equal(terms["inverse_dynamics_loss"], twin_terms["inverse_dynamics_loss"])
    for a, b in zip(model.inverse_dynamics.parameters(), twin.inverse_dynamics.parameters(), strict=True):
        assert th.equal(a, b)


def test_inverse_dynamics_is_refused_with_actions_or_observations_it_cannot_read(cartpole_demos):
    with pytest.raises(ValueError, match=r"these demos have actions \('acts'\)"):
        IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, state_only_expert_term="inverse_dynamics")
    with pytest.raises(ValueError, match="needs flat Box or Discrete observations, got Dict"):
        check_observation_space(gym.spaces.Dict({"a": gym.spaces.Box(-1, 1, (2,))}))
    with pytest.raises(ValueError, match="needs flat Box or Discrete observations"):
        check_observation_space(gym.spaces.Box(0, 255, (3, 32, 32), dtype=np.uint8))


def test_the_soft_q_update_takes_the_labelled_actions_in_the_expert_term(cartpole_demos, monkeypatch):
    model = tiny_state_only_model("CartPole-v1", cartpole_demos.without_actions(), "inverse_dynamics")
    model.learn(30)
    seen: dict[str, th.Tensor] = {}
    label_batch, critic_objective = model._label_expert_actions, model._critic_objective

    def recording_labels(batch):
        labelled, terms = label_batch(batch)
        seen["batch"] = labelled
        return labelled, terms

    def recording_objective(q_sa, *args):
        batch = seen["batch"]
        with th.no_grad():
            seen["expected"] = model.policy.q_values(batch.observations).gather(1, batch.actions.long()).flatten()
        seen["q_sa"] = q_sa.detach()
        return critic_objective(q_sa, *args)

    monkeypatch.setattr(model, "_label_expert_actions", recording_labels)
    monkeypatch.setattr(model, "_critic_objective", recording_objective)
    model.train(1, batch_size=8)
    th.testing.assert_close(seen["q_sa"], seen["expected"])  # Q(s_E, label) and Q(s, a) of the agent's rows


def test_auto_is_the_inverse_dynamics_labels_on_flat_observations(cartpole_demos, tmp_path):
    # "auto" (the default) trains exactly as the labels asked for by name: same seed, same losses, same networks
    states = cartpole_demos.without_actions()
    models = {}
    for expert_term in ("auto", "inverse_dynamics"):
        models[expert_term] = tiny_state_only_model("CartPole-v1", states, expert_term)
        models[expert_term].learn(60)
    auto, named = models["auto"], models["inverse_dynamics"]
    assert auto.logger.name_to_value["train/loss"] == named.logger.name_to_value["train/loss"]
    for a, b in zip(auto.inverse_dynamics.parameters(), named.inverse_dynamics.parameters(), strict=True):
        assert th.equal(a, b)
    assert IQLearn("MlpPolicy", "CartPole-v1", expert_data=states).state_only_expert_term == "auto"
    auto.save(tmp_path / "auto.zip")
    loaded = IQLearn.load(tmp_path / "auto.zip")
    assert loaded.state_only_expert_term == "auto" and loaded.inverse_dynamics is not None
    for a, b in zip(auto.inverse_dynamics.parameters(), loaded.inverse_dynamics.parameters(), strict=True):
        assert th.equal(a, b)


def test_auto_builds_no_labeller_for_demos_with_actions_until_demos_without_them_come(cartpole_demos, tmp_path):
    model = IQLearn("MlpPolicy", "CartPole-v1", expert_data=cartpole_demos, policy_kwargs=TINY)
    assert model.inverse_dynamics is None and not model.state_only
    model.save(tmp_path / "with_actions.zip")
    assert IQLearn.load(tmp_path / "with_actions.zip").inverse_dynamics is None
    model.set_expert_data(cartpole_demos.without_actions())
    assert model.state_only and model.inverse_dynamics is not None and not model._expert_term_over_policy()


def test_auto_takes_the_policys_action_where_the_labeller_cannot_read_the_observations():
    images = gym.spaces.Box(0, 255, (3, 32, 32), dtype=np.uint8)
    for observation_space, expected in ((images, "sample"), (gym.spaces.Box(-1, 1, (4,)), "inverse_dynamics")):
        model = types.SimpleNamespace(state_only_expert_term="auto", observation_space=observation_space)
        assert IQLearn._state_only_expert_term_in_use(model) == expected
    named = types.SimpleNamespace(state_only_expert_term="expectation", observation_space=images)
    assert IQLearn._state_only_expert_term_in_use(named) == "expectation"
