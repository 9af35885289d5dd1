"""The kinds RWRL's combined challenge adds (dropped, stuck and late observations; held and
noisy pushes; late rewards; a pole whose mass follows its length): each wrapper against the
rule of cartpole_rl.perturbations worked out by hand, their order in Perturb, and each kind's
draws untouched by the others."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import cartpole_rl  # noqa: F401  (registers the env ids)
from cartpole_rl import Perturbation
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
)

SWING_UP = "cartpole_rl/CartPoleSwingUp-v0"  # no early end: long episodes of known length


class AppliedPushes(gym.Wrapper):
    """Notes the action and the ``force_mag`` each step of the env runs with."""

    def __init__(self, env):
        super().__init__(env)
        self.applied = []

    def step(self, action):
        self.applied.append((int(action), float(self.env.unwrapped.force_mag)))
        return self.env.step(action)


def observations(env, seed, steps, actions=None):
    obs, _ = env.reset(seed=seed)
    seen = [np.asarray(obs).copy()]
    for t in range(steps):
        obs, *_ = env.step(1 if actions is None else actions[t])
        seen.append(np.asarray(obs).copy())
    return np.stack(seen)


def by_hand_faults(plain, u, p, n, stuck):
    """The dropped (or stuck) rule of the module docstring, one value at a time."""
    left = [0] * plain.shape[1]
    out = []
    for t, row in enumerate(plain):
        seen = row.copy()
        for j in range(len(row)):
            if left[j] == 0 and u[t, j] < p:
                left[j] = n
            if left[j] > 0:
                seen[j] = (out[-1][j] if out else row[j]) if stuck else 0.0
                left[j] -= 1
        out.append(seen)
    return np.stack(out)


@pytest.mark.parametrize(("wrapper", "kind", "stuck"), [
    (DroppedObservations, "dropped", False), (StuckObservations, "stuck", True),
])  # fmt: skip
def test_a_faulty_value_is_held_for_n_observations_from_a_uniform_below_p(wrapper, kind, stuck):
    plain = observations(gym.make(SWING_UP), 4, 60)
    seen = observations(wrapper(gym.make(SWING_UP), 0.1, 3), 4, 60)
    u = episode_generator(4, kind).random((61, 4))  # four per observation, the reset one too
    expected = by_hand_faults(plain, u, 0.1, 3, stuck)
    np.testing.assert_array_equal(seen, expected)
    assert seen.dtype == np.float32
    faulty = seen != plain
    assert 4 <= faulty.sum() < faulty.size / 2  # some held, most not


def test_a_stuck_value_repeats_what_it_returned_and_reset_forgets_it():
    env = StuckObservations(gym.make(SWING_UP), 1.0, 2)
    for seed in (0, 1):
        plain = observations(gym.make(SWING_UP), seed, 5)
        # p = 1: each fault restarts the moment one ends, repeating the value it returned
        # (the first observation, whatever the env does), and a new episode starts afresh
        np.testing.assert_array_equal(observations(env, seed, 5), plain[[0] * 6])


@pytest.mark.parametrize("delay", [0, 1, 4])
def test_observation_delay_shows_the_observation_of_t_minus_k(delay):
    plain = observations(gym.make(SWING_UP), 2, 12)
    seen = observations(ObservationDelay(gym.make(SWING_UP), delay), 2, 12)
    np.testing.assert_array_equal(seen, plain[[max(0, t - delay) for t in range(13)]])


def test_observation_stages_go_noise_dropped_stuck_delay():
    p = Perturbation(obs_noise=0.05, dropped_obs=0.2, dropped_steps=2, stuck_obs=0.2,
                     stuck_steps=3, obs_delay=2)  # fmt: skip
    env = Perturb(gym.make(SWING_UP), p)
    assert [type(layer) for layer in env.layers] == [
        ObservationDelay, StuckObservations, DroppedObservations, ObservationNoise,
    ]  # fmt: skip
    inner = ObservationNoise(gym.make(SWING_UP), 0.05)
    by_hand = ObservationDelay(StuckObservations(DroppedObservations(inner, 0.2, 2), 0.2, 3), 2)
    np.testing.assert_array_equal(observations(env, 8, 40), observations(by_hand, 8, 40))


class AppliedActions(gym.Wrapper):
    def __init__(self, env):
        super().__init__(env)
        self.applied = []

    def step(self, action):
        self.applied.append(int(action))
        return self.env.step(action)


@pytest.mark.parametrize(("steps", "delay"), [(1, 0), (3, 0), (2, 3)])
def test_action_repetition_holds_the_action_of_t_0_n_2n(steps, delay):
    recorder = AppliedActions(gym.make(SWING_UP))
    env = Perturb(recorder, Perturbation(action_repeat=steps, action_delay=delay))
    chosen = [1, 0, 0, 1, 1, 0, 1, 0, 0, 1, 1]
    for _ in range(2):  # reset starts anew
        recorder.applied.clear()
        env.reset(seed=0)
        for action in chosen:
            env.step(action)
        delayed = [chosen[max(0, t - delay)] for t in range(len(chosen))]
        assert recorder.applied == [delayed[steps * (t // steps)] for t in range(len(chosen))]


def test_action_noise_pushes_with_the_clipped_noisy_force_and_puts_force_mag_back():
    recorder = AppliedPushes(gym.make("CartPole-v1"))
    env = ActionNoise(recorder, 0.5)
    env.reset(seed=3)
    chosen = [1, 0, 1, 1, 0, 0, 1, 0]
    forces = [env.step(a)[-1]["force"] for a in chosen]
    z = episode_generator(3, "action_noise").standard_normal(len(chosen))
    expected = [min(10.0, max(-10.0, (10.0 if a == 1 else -10.0) + 0.5 * 10.0 * zt))
                for a, zt in zip(chosen, z, strict=True)]  # fmt: skip
    assert forces == expected
    assert recorder.applied == [(1 if f > 0 else 0, abs(f)) for f in expected]
    assert any(abs(f) == 10.0 for f in forces) and any(abs(f) < 10.0 for f in forces)
    assert env.unwrapped.force_mag == 10.0


def test_action_noise_is_a_fraction_of_each_episode_s_motor():
    recorder = AppliedPushes(gym.make("CartPole-v1"))
    env = Perturb(recorder, Perturbation(ranges={"force_mag": (2.0, 4.0)}, action_noise=0.1))
    for seed in (0, 1):
        recorder.applied.clear()
        _, info = env.reset(seed=seed)
        motor = info["physics"]["force_mag"]
        z = episode_generator(seed, "action_noise").standard_normal(5)
        forces = [env.step(1)[-1]["force"] for _ in range(5)]
        assert forces == [min(motor, motor + 0.1 * motor * zt) for zt in z]
        assert env.unwrapped.force_mag == motor


def test_the_swing_up_env_reads_its_push_at_every_step():
    noisy = ActionNoise(gym.make(SWING_UP), 0.4)
    plain = gym.make(SWING_UP)
    noisy.reset(seed=5)
    plain.reset(seed=5)
    for action in [1, 1, 0, 1, 0, 0, 1, 1]:
        force = noisy.step(action)[-1]["force"]
        plain.unwrapped.force_mag = abs(force)
        plain.step(1 if force > 0 else 0)
        assert (noisy.unwrapped.state == plain.unwrapped.state).all()
    assert noisy.unwrapped.force_mag == 10.0


def test_reward_delay_gives_each_reward_k_steps_late_and_nothing_else_changes():
    plain, late = gym.make(SWING_UP), RewardDelay(gym.make(SWING_UP), 3)
    plain.reset(seed=1)
    late.reset(seed=1)
    paid, told = [], []
    for _ in range(10):
        obs, reward, *_ = plain.step(0)
        obs_late, reward_late, *_ = late.step(0)
        paid.append(reward)
        told.append(reward_late)
        assert (obs == obs_late).all()
    assert told == [paid[max(0, t - 3)] for t in range(10)]


def test_the_pole_s_mass_follows_its_drawn_length():
    env = RandomizePhysics(gym.make("cartpole_rl/CartPole-v1", length=1.0, masspole=0.3),
                           {"length": (0.5, 2.0)}, masspole_with_length=True)  # fmt: skip
    for seed in range(3):
        _, info = env.reset(seed=seed)
        drawn = info["physics"]
        assert drawn["masspole"] == 0.3 * (drawn["length"] / 1.0)
        base = env.unwrapped
        assert (base.masspole, base.polemass_length) == (
            drawn["masspole"], drawn["masspole"] * drawn["length"],
        )  # fmt: skip
    env.restore_nominal()
    assert (env.unwrapped.length, env.unwrapped.masspole) == (1.0, 0.3)
    assert gym.make(env.spec).masspole_with_length  # the spec keeps it


FULL = Perturbation(
    ranges={"length": (0.3, 0.9)}, masspole_with_length=True, obs_noise=0.1, dropped_obs=0.2,
    dropped_steps=2, stuck_obs=0.2, stuck_steps=3, obs_delay=2, action_delay=1,
    sticky_actions=0.3, action_repeat=2, action_noise=0.3, reward_delay=3,
)  # fmt: skip
ALONE = {
    RandomizePhysics: Perturbation(ranges={"length": (0.3, 0.9)}, masspole_with_length=True),
    ObservationNoise: Perturbation(obs_noise=0.1),
    DroppedObservations: Perturbation(dropped_obs=0.2, dropped_steps=2),
    StuckObservations: Perturbation(stuck_obs=0.2, stuck_steps=3),
    StickyActions: Perturbation(sticky_actions=0.3),
    ActionNoise: Perturbation(action_noise=0.3),
}


@pytest.mark.parametrize("kind", list(ALONE), ids=lambda cls: cls.__name__)
def test_adding_kinds_never_changes_a_kind_s_draws(kind):
    # each kind's generator is where it would be alone, after every step of two episodes
    # (the second reset without a seed continues it), whatever else is drawn around it
    stacks = [Perturb(gym.make(SWING_UP), p) for p in (ALONE[kind], FULL)]
    layers = [next(layer for layer in env.layers if type(layer) is kind) for env in stacks]
    actions = np.random.default_rng(0).integers(0, 2, size=25)
    for seed in (6, None):
        infos = [env.reset(seed=seed)[1] for env in stacks]
        if kind is RandomizePhysics:
            assert infos[0]["physics"] == infos[1]["physics"]
        for action in actions:
            for env in stacks:
                env.step(int(action))
            states = [layer._rng.bit_generator.state for layer in layers]
            assert states[0] == states[1]


def test_the_rwrl_hard_stack_in_order():
    env = Perturb(gym.make("CartPole-v1"), "rwrl-hard")
    assert [type(layer) for layer in reversed(env.layers)] == [
        RandomizePhysics, ActionNoise, ObservationNoise, DroppedObservations, StuckObservations,
        ObservationDelay, ActionRepetition, ActionDelay, RewardDelay,
    ]  # fmt: skip
    _, info = env.reset(seed=0)
    assert info["physics"]["masspole"] == 0.1 * info["physics"]["length"] / 0.5


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda e: DroppedObservations(e, 1.5, 1), r"DroppedObservations: probability: expected"),
        (lambda e: StuckObservations(e, 0.1, 0), r"StuckObservations: steps: expected an integer"),
        (lambda e: ObservationDelay(e, -1), r"ObservationDelay: delay: expected an integer >= 0"),
        (lambda e: ActionRepetition(e, 0), r"ActionRepetition: steps: expected an integer >= 1"),
        (lambda e: ActionNoise(e, -0.5), r"ActionNoise: sigma: expected a finite number >= 0"),
        (lambda e: RewardDelay(e, 1.5), r"RewardDelay: delay: expected an integer >= 0"),
        (lambda e: RandomizePhysics(e, {"masspole": (0.1, 0.2)}, masspole_with_length=True),
         "needs a length range and no masspole range"),
        (lambda e: ActionNoise(gym.make("Acrobot-v1"), 0.1), r"'Acrobot-v1' is not one"),
        (lambda e: DroppedObservations(gym.make("FrozenLake-v1"), 0.1, 1), "needs a Box"),
    ],
)  # fmt: skip
def test_bad_wrapper_arguments_are_refused_naming_the_wrapper(make, match):
    with pytest.raises(UsageError, match=match):
        make(gym.make("CartPole-v1"))
