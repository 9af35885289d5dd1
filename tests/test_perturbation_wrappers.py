"""The perturbation wrappers do what cartpole_rl.perturbations specifies, single and vector."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import cartpole_rl  # noqa: F401  (registers the env ids)
from cartpole_rl import Perturbation
from cartpole_rl.envs.physics import CartPolePhysics, nominal_physics
from cartpole_rl.errors import UsageError
from cartpole_rl.perturbations import episode_generator
from cartpole_rl.wrappers import (
    ActionDelay,
    ActionNoise,
    ActionRepetition,
    DroppedObservations,
    ObservationDelay,
    ObservationNoise,
    Perturb,
    RandomizePhysics,
    RewardDelay,
    StickyActions,
    StuckObservations,
    vector,
)


class AppliedActions(gym.Wrapper):
    """Notes the actions that reach the env."""

    def __init__(self, env):
        super().__init__(env)
        self.applied = []

    def step(self, action):
        self.applied.append(int(action))
        return self.env.step(action)


def cartpole(**kwargs):
    return gym.make("cartpole_rl/CartPole-v1", **kwargs) if kwargs else gym.make("CartPole-v1")


def test_randomize_physics_sets_the_constants_and_the_cached_ones():
    env = RandomizePhysics(cartpole(masscart=2.0), {"length": "0.3:0.9", "masspole": (0.05, 0.5)})
    seen = set()
    for seed in range(5):
        _, info = env.reset(seed=seed)
        base = env.unwrapped
        drawn = info["physics"]
        assert (base.length, base.masspole, base.masscart) == (
            drawn["length"], drawn["masspole"], 2.0,
        )  # fmt: skip
        assert base.total_mass == drawn["masspole"] + 2.0
        assert base.polemass_length == drawn["masspole"] * drawn["length"]
        assert 0.3 <= drawn["length"] < 0.9 and 0.05 <= drawn["masspole"] < 0.5
        CartPolePhysics.from_env(base)  # consistent: from_env checks the cached values
        seen.add(drawn["length"])
    assert len(seen) == 5
    assert nominal_physics(env) == CartPolePhysics(masscart=2.0)
    env.restore_nominal()
    assert CartPolePhysics.from_env(env) == CartPolePhysics(masscart=2.0)


def test_the_episode_starts_where_the_unperturbed_one_does():
    plain = cartpole()
    env = Perturb(cartpole(), "realworld-hard")
    for seed in (0, 3, 99):
        plain.reset(seed=seed)
        env.reset(seed=seed)
        assert (env.unwrapped.state == plain.unwrapped.state).all()


def test_observation_noise_changes_what_the_agent_sees_not_the_state():
    plain = cartpole()
    env = ObservationNoise(cartpole(), sigma=[0.1, 0.0, 0.2, 0.0])
    obs, _ = env.reset(seed=4)
    plain_obs, _ = plain.reset(seed=4)
    rng = episode_generator(4, "noise")
    sigma = np.array([0.1, 0.0, 0.2, 0.0])
    for _ in range(10):
        expected = (plain_obs.astype(np.float64) + sigma * rng.standard_normal(4)).astype("f4")
        assert obs.dtype == np.float32 and (obs == expected).all()
        assert obs[1] == plain_obs[1] and obs[0] != plain_obs[0]
        assert (env.unwrapped.state == plain.unwrapped.state).all()
        obs, *_ = env.step(1)
        plain_obs, *_ = plain.step(1)


@pytest.mark.parametrize("delay", [0, 1, 3])
def test_action_delay_applies_the_action_chosen_delay_steps_before(delay):
    recorder = AppliedActions(cartpole())
    env = ActionDelay(recorder, delay)
    chosen = [1, 0, 0, 1, 1, 0, 1]
    for _ in range(2):  # reset empties the line
        recorder.applied.clear()
        env.reset(seed=0)
        for action in chosen:
            env.step(action)
        assert recorder.applied == [chosen[max(0, t - delay)] for t in range(len(chosen))]


def test_sticky_actions_repeat_the_previous_applied_action_when_u_is_below_p():
    recorder = AppliedActions(cartpole())
    env = StickyActions(recorder, 0.5)
    env.reset(seed=2)
    chosen = [t % 2 for t in range(9)]
    for action in chosen:
        env.step(action)
    u = episode_generator(2, "sticky").random(8)  # one uniform per step t >= 1
    expected = [chosen[0]]
    for t in range(1, 9):
        expected.append(expected[-1] if u[t - 1] < 0.5 else chosen[t])
    assert recorder.applied == expected and expected != chosen


def test_sticky_one_keeps_the_first_action_and_zero_never_sticks():
    for p, expected in ((1.0, [0] * 6), (0.0, [0, 1, 0, 1, 0, 1])):
        recorder = AppliedActions(cartpole())
        env = StickyActions(recorder, p)
        env.reset(seed=0)
        for t in range(6):
            env.step(t % 2)
        assert recorder.applied == expected


def test_delay_comes_before_the_sticky_choice_in_perturb():
    p = Perturbation(action_delay=2, sticky_actions=0.4)
    env = Perturb(cartpole(), p)
    assert [type(layer) for layer in env.layers] == [ActionDelay, StickyActions]
    recorder = AppliedActions(cartpole())
    by_hand = ActionDelay(StickyActions(recorder, 0.4), 2)
    layers = Perturb(AppliedActions(cartpole()), p)
    chosen = [1, 1, 0, 0, 1, 0, 1, 1, 0, 1]
    for stack in (by_hand, layers):
        stack.reset(seed=5)
        for action in chosen:
            stack.step(action)
    assert layers.base_env.applied == recorder.applied


def test_reset_with_a_seed_restarts_the_generators_and_without_one_continues_them():
    def episodes(env, seeds):
        out = []
        for seed in seeds:
            obs, info = env.reset(seed=seed)
            out.append((obs.tolist(), info["physics"]))
        return out

    first = episodes(Perturb(cartpole(), "realworld-medium"), [3, None, None])
    again = episodes(Perturb(cartpole(), "realworld-medium"), [3, None, None])
    assert first == again
    assert first[0] != first[1] != first[2]
    restarted = episodes(Perturb(cartpole(), "realworld-medium"), [3, None, 3])
    assert restarted[2] == first[0]


def test_noise_never_changes_the_sampled_physics():
    with_noise = Perturb(cartpole(), Perturbation.preset("packer-random").replace(obs_noise=0.1))
    without = Perturb(cartpole(), "packer-random")
    for seed in range(5):
        assert with_noise.reset(seed=seed)[1] == without.reset(seed=seed)[1]


def test_perturb_spec_lists_it_alone_and_rebuilds_the_same_stack():
    env = Perturb(cartpole(length=0.8), "packer-extreme")
    names = [w.name for w in env.spec.additional_wrappers]
    assert names == ["Perturb"]
    rebuilt = gym.make(env.spec)
    assert rebuilt.perturbation == env.perturbation
    assert rebuilt.unwrapped.length == 0.8
    assert env.spec.to_json()  # JSON-able, as RecordEpisodes stores it


def test_wrappers_refuse_what_they_cannot_perturb():
    with pytest.raises(UsageError, match=r"'Acrobot-v1' is not one"):
        RandomizePhysics(gym.make("Acrobot-v1"), {"length": (0.3, 0.9)})
    with pytest.raises(UsageError, match=r"'Acrobot-v1' is not one"):
        Perturb(gym.make("Acrobot-v1"), "realworld-easy")
    with pytest.raises(UsageError, match="sigma has 2 values, but the observation has 4"):
        ObservationNoise(cartpole(), [0.1, 0.2])
    with pytest.raises(UsageError, match="ActionDelay: delay: expected an integer >= 0"):
        ActionDelay(cartpole(), -1)
    with pytest.raises(UsageError, match=r"repeat_action_probability: expected a probability"):
        StickyActions(cartpole(), 2.0)
    with pytest.raises(UsageError, match="did you mean 'length'"):
        RandomizePhysics(cartpole(), {"lenght": (0.3, 0.9)})


def test_swing_up_steps_with_the_randomised_physics():
    env = RandomizePhysics(gym.make("cartpole_rl/CartPoleSwingUp-v0"), {"force_mag": (15, 20)})
    plain = gym.make("cartpole_rl/CartPoleSwingUp-v0", force_mag=10.0)
    env.reset(seed=0)
    plain.reset(seed=0)
    assert env.step(1)[0][1] > plain.step(1)[0][1] > 0  # a stronger push, a faster cart


@pytest.mark.parametrize(
    ("make", "single"),
    [
        (lambda e: vector.Perturb(e, "realworld-hard"), lambda e: Perturb(e, "realworld-hard")),
        (lambda e: vector.RandomizePhysics(e, {"length": (0.3, 0.9)}),
         lambda e: RandomizePhysics(e, {"length": (0.3, 0.9)})),
        (lambda e: vector.ObservationNoise(e, 0.1), lambda e: ObservationNoise(e, 0.1)),
        (lambda e: vector.ActionDelay(e, 2), lambda e: ActionDelay(e, 2)),
        (lambda e: vector.StickyActions(e, 0.5), lambda e: StickyActions(e, 0.5)),
        (lambda e: vector.Perturb(e, "rwrl-medium"), lambda e: Perturb(e, "rwrl-medium")),
        (lambda e: vector.RandomizePhysics(e, {"length": (0.3, 0.9)}, masspole_with_length=True),
         lambda e: RandomizePhysics(e, {"length": (0.3, 0.9)}, masspole_with_length=True)),
        (lambda e: vector.DroppedObservations(e, 0.2, 3),
         lambda e: DroppedObservations(e, 0.2, 3)),
        (lambda e: vector.StuckObservations(e, 0.2, 3), lambda e: StuckObservations(e, 0.2, 3)),
        (lambda e: vector.ObservationDelay(e, 2), lambda e: ObservationDelay(e, 2)),
        (lambda e: vector.ActionRepetition(e, 3), lambda e: ActionRepetition(e, 3)),
        (lambda e: vector.ActionNoise(e, 0.5), lambda e: ActionNoise(e, 0.5)),
        (lambda e: vector.RewardDelay(e, 2), lambda e: RewardDelay(e, 2)),
    ],
)  # fmt: skip
def test_vector_versions_equal_the_single_env_wrapper_on_each_sub_env(make, single):
    envs = make(gym.make_vec("CartPole-v1", num_envs=3, vectorization_mode="sync"))
    assert envs._saved_kwargs  # records its constructor arguments
    singles = [single(cartpole()) for _ in range(3)]
    obs, _ = envs.reset(seed=10)
    assert obs.tolist() == [env.reset(seed=10 + i)[0].tolist() for i, env in enumerate(singles)]
    rng = np.random.default_rng(0)
    starting = np.zeros(3, dtype=bool)
    autoresets = 0
    for _ in range(60):  # NEXT_STEP autoreset: the sub-env resets without a seed
        actions = rng.integers(0, 2, size=3)
        obs, _, term, trunc, _ = envs.step(actions)
        for i, env in enumerate(singles):
            expected = env.reset()[0] if starting[i] else env.step(int(actions[i]))[0]
            assert obs[i].tolist() == expected.tolist()
        starting = term | trunc
        autoresets += int(starting.sum())
    assert autoresets >= 3


def test_vector_versions_need_a_sync_vector_env():
    with pytest.raises(UsageError, match="vector Perturb needs a SyncVectorEnv"):
        vector.Perturb(
            gym.make_vec("CartPole-v1", 2, vectorization_mode="vector_entry_point"), "nominal"
        )
