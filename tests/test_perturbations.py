"""Perturbation: validation, presets, composition, plain data; the draws it is defined by."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import yaml

from cartpole_rl import Perturbation
from cartpole_rl.errors import UsageError
from cartpole_rl.perturbations import (
    PRESET_NOTES,
    PRESETS,
    SALTS,
    draw_physics,
    episode_generator,
    parse_range,
    sample_range,
    with_pole_mass,
)
from cartpole_rl.rwrl import CHALLENGES, preset_fields


@pytest.mark.parametrize(
    ("fields", "match"),
    [
        ({"ranges": {"length": (0.5, 0.5)}}, r"length: empty interval \[0.5, 0.5\]"),
        ({"ranges": {"length": []}}, r"length: expected an interval \[lo, hi\]"),
        ({"ranges": {"length": (0.9, 0.3)}}, r"reversed interval \[0.9, 0.3\]; write \[0.3, 0.9\]"),
        (
            {"ranges": {"force_mag": [(1, 5), (4, 20)]}},
            r"force_mag: intervals \[1.0, 5.0\] and \[4.0, 20.0\] overlap",
        ),
        ({"ranges": {"masspole": (-0.1, 0.5)}}, r"masspole > 0, but the range starts at -0.1"),
        ({"ranges": {"length": (0.1, float("inf"))}}, "is not finite"),
        ({"ranges": {"length": "0.3-0.9"}}, r"'lo:hi'.*but got '0.3-0.9'"),
        ({"ranges": {"gravity": (1, 2)}}, r"'gravity' is not a physics parameter.*force_mag, "),
        ({"ranges": {"lenght": (1, 2)}}, r"did you mean 'length'\?"),
        ({"ranges": [("length", 1, 2)]}, "expected physics parameter -> range"),
        ({"obs_noise": -0.1}, r"every sigma must be finite and >= 0, but got -0.1"),
        ({"obs_noise": (0.1, 0.1)}, r"one sigma >= 0 or four"),
        ({"obs_noise": "loud"}, r"one sigma >= 0 or four"),
        ({"action_delay": -1}, r"action_delay: expected an integer >= 0 \(steps\), but got -1"),
        ({"action_delay": 1.5}, "action_delay: expected an integer"),
        ({"action_delay": True}, "action_delay: expected an integer"),
        ({"sticky_actions": 1.5}, r"sticky_actions: expected a probability in \[0, 1\]"),
        ({"sticky_actions": -0.1}, r"sticky_actions: expected a probability in \[0, 1\]"),
        ({"dropped_obs": 1.5}, r"dropped_obs: expected a probability in \[0, 1\], but got 1.5"),
        ({"stuck_obs": "often"}, r"stuck_obs: expected a probability in \[0, 1\]"),
        ({"dropped_steps": 0}, r"dropped_steps: expected an integer >= 1 \(steps\), but got 0"),
        ({"stuck_steps": 2.5}, r"stuck_steps: expected an integer >= 1 \(steps\)"),
        ({"obs_delay": -3}, r"obs_delay: expected an integer >= 0 \(steps\), but got -3"),
        ({"reward_delay": True}, "reward_delay: expected an integer >= 0"),
        ({"action_repeat": 0}, r"action_repeat: expected an integer >= 1 \(steps\), but got 0"),
        ({"action_noise": -0.1}, "action_noise: expected a finite number >= 0, but got -0.1"),
        ({"action_noise": float("nan")}, "action_noise: expected a finite number >= 0"),
        ({"action_noise": (0.1, 0.2)}, "action_noise: expected a finite number >= 0"),
        ({"masspole_with_length": "yes"}, "masspole_with_length: expected true or false"),
        ({"masspole_with_length": True}, "needs a length range and no masspole range"),
        (
            {"masspole_with_length": True, "ranges": {"length": (0.3, 0.9), "masspole": (1, 2)}},
            r"no masspole range, but the ranges are \['length', 'masspole'\]",
        ),
    ],
)
def test_bad_values_are_refused_naming_the_value_and_what_is_allowed(fields, match) -> None:
    with pytest.raises(UsageError, match=match):
        Perturbation(**fields)


def test_ranges_are_normalised_sorted_and_in_draw_order() -> None:
    p = Perturbation(ranges={"masspole": "0.5:1,0.01:0.05", "force_mag": [5, 15]})
    assert list(p.ranges) == ["force_mag", "masspole"]
    assert p.ranges["masspole"] == ((0.01, 0.05), (0.5, 1.0))
    same = {"force_mag": ((5.0, 15.0),), "masspole": [[0.01, 0.05], [0.5, 1]]}
    assert p == Perturbation(ranges=same)
    assert parse_range("1:5,5:10", "x") == ((1.0, 5.0), (5.0, 10.0))  # touching is disjoint


def test_the_presets_are_the_issue_s_numbers() -> None:
    assert list(PRESETS) == [
        "nominal", "packer-random", "packer-extreme",
        "realworld-easy", "realworld-medium", "realworld-hard",
        "rwrl-easy", "rwrl-medium", "rwrl-hard",
    ]  # fmt: skip
    assert set(PRESET_NOTES) == set(PRESETS)
    assert PRESETS["nominal"].is_nominal and Perturbation().is_nominal
    assert len(set(PRESETS.values())) == 9 and Perturbation() in {PRESETS["nominal"]}
    assert PRESETS["packer-random"].ranges == {
        "force_mag": ((5.0, 15.0),), "length": ((0.25, 0.75),), "masspole": ((0.05, 0.5),),
    }  # fmt: skip
    assert PRESETS["packer-extreme"].ranges == {
        "force_mag": ((1.0, 5.0), (15.0, 20.0)),
        "length": ((0.05, 0.25), (0.75, 1.0)),
        "masspole": ((0.01, 0.05), (0.5, 1.0)),
    }
    hard = PRESETS["realworld-hard"]
    assert (hard.obs_noise, hard.action_delay, hard.sticky_actions) == (0.05, 3, 0.2)
    assert hard.ranges == {
        "force_mag": ((5.0, 15.0),), "length": ((0.2, 1.2),), "masspole": ((0.02, 0.5),),
    }  # fmt: skip
    medium, easy = PRESETS["realworld-medium"], PRESETS["realworld-easy"]
    assert (medium.obs_noise, medium.action_delay, medium.sticky_actions) == (0.03, 2, 0.1)
    assert medium.ranges == {"length": ((0.3, 0.9),), "masspole": ((0.05, 0.3),)}
    assert (easy.obs_noise, easy.action_delay, easy.sticky_actions) == (0.01, 1, 0.05)
    assert easy.ranges == {"length": ((0.4, 0.6),)}
    assert all(p.name == name for name, p in PRESETS.items())


def test_unknown_preset_suggests_the_near_miss() -> None:
    expected = r"preset 'packer-randm' \(did you mean 'packer-random'\?\); presets: nominal, "
    with pytest.raises(UsageError, match=expected):
        Perturbation.preset("packer-randm")


def test_presets_compose_with_explicit_values() -> None:
    base = Perturbation.preset("packer-random")
    p = base.replace(obs_noise=0.02, ranges={"length": "0.3:0.9", "masspole": None})
    assert p.name == "packer-random+length+masspole+obs_noise"
    assert p.ranges == {"force_mag": ((5.0, 15.0),), "length": ((0.3, 0.9),)}
    assert p.obs_noise == 0.02 and base.obs_noise == 0.0  # the preset is unchanged
    assert base.replace(obs_noise=0.0).name == "packer-random"  # nothing changed
    assert base.replace(name="mine", sticky_actions=0.1).name == "mine"
    with pytest.raises(UsageError, match="no field 'noise'"):
        base.replace(noise=0.1)
    with pytest.raises(UsageError, match="sticky_actions: expected a probability"):
        base.replace(sticky_actions=2)


@pytest.mark.parametrize("name", list(PRESETS))
def test_plain_data_round_trips_through_json_and_yaml(name) -> None:
    p = PRESETS[name].replace(obs_noise=(0.01, 0.0, 0.02, 0.0))
    data = p.to_dict()
    assert Perturbation.from_dict(yaml.safe_load(yaml.safe_dump(data))) == p
    assert Perturbation.from_dict(data).name == p.name


def test_from_dict_reads_a_preset_name_or_a_preset_with_overrides() -> None:
    assert Perturbation.from_dict("realworld-easy") is PRESETS["realworld-easy"]
    p = Perturbation.from_dict({"preset": "realworld-easy", "sticky_actions": 0.2})
    assert p == PRESETS["realworld-easy"].replace(sticky_actions=0.2)
    assert p.name == "realworld-easy+sticky_actions"
    assert Perturbation.coerce(None) is None and Perturbation.coerce(p) is p
    with pytest.raises(UsageError, match="unknown key 'noise'; allowed: preset, ranges"):
        Perturbation.from_dict({"noise": 0.1})
    with pytest.raises(UsageError, match="expected a preset name or a mapping"):
        Perturbation.from_dict(3)


def test_describe_says_what_each_preset_does() -> None:
    assert Perturbation().describe() == "no perturbation"
    assert PRESETS["realworld-hard"].describe() == (
        "obs noise sigma 0.05, action delay 3, sticky p 0.2, force_mag U[5, 15], "
        "length U[0.2, 1.2], masspole U[0.02, 0.5]"
    )


def test_an_interval_is_chosen_in_proportion_to_its_width() -> None:
    union = ((1.0, 5.0), (15.0, 20.0))
    assert sample_range(union, 0.0, 0.0) == 1.0
    assert sample_range(union, 4 / 9 - 1e-9, 0.5) == 3.0
    assert sample_range(union, 4 / 9 + 1e-9, 0.5) == 17.5
    rng = np.random.default_rng(0)
    values = np.array([draw_physics(rng, {"force_mag": union})["force_mag"] for _ in range(9000)])
    assert ((values >= 1) & (values < 5) | (values >= 15) & (values < 20)).all()
    assert np.mean(values < 10) == pytest.approx(4 / 9, abs=0.02)
    assert np.mean(values[values < 10]) == pytest.approx(3.0, abs=0.05)


def test_each_kind_draws_from_its_own_generator_of_the_episode_seed() -> None:
    assert set(SALTS) == {"physics", "noise", "sticky", "action_noise", "dropped", "stuck"}
    assert len(set(SALTS.values())) == 6
    first = episode_generator(7, "physics").random(3)
    assert (first == episode_generator(7, "physics").random(3)).all()
    assert not (first == episode_generator(8, "physics").random(3)).any()
    assert not (first == episode_generator(7, "noise").random(3)).any()
    expected = np.random.default_rng(np.random.SeedSequence([7, SALTS["physics"]])).random(3)
    assert (first == expected).all()


def test_physics_draws_use_two_uniforms_per_key_in_the_fixed_order() -> None:
    ranges = Perturbation(ranges={"masscart": (0.5, 1.5), "length": (0.3, 0.9)}).ranges
    u = episode_generator(0, "physics").random(4)
    assert draw_physics(episode_generator(0, "physics"), ranges) == {
        "length": 0.3 + u[1] * (0.9 - 0.3),
        "masscart": 0.5 + u[3] * (1.5 - 0.5),
    }


@pytest.mark.parametrize("draw", ["standard_normal", "random"])
@pytest.mark.parametrize("shape", [(4,), ()])
def test_a_block_of_draws_is_the_same_numbers_as_one_draw_at_a_time(shape, draw) -> None:
    # the batched evaluator draws noise, fault, sticky and push draws in blocks; the wrappers
    # one by one (four values of an observation, or one scalar of a step)
    for seed in range(20):
        block, steps = episode_generator(seed, "noise"), episode_generator(seed, "noise")
        n = 1 + seed * 7
        together = getattr(block, draw)((n, *shape))
        one_by_one = np.stack([getattr(steps, draw)(*([shape] if shape else [])) for _ in range(n)])
        assert (together == one_by_one).all()
        assert block.random() == steps.random()  # and the streams go on alike


def test_rwrl_challenges_are_the_suite_s_definitions() -> None:
    # realworldrl_suite/environments/realworld_env.py get_combined_challenge, cartpole.py
    # realworld_balance: (easy, medium, hard)
    levels = [CHALLENGES[level] for level in ("easy", "medium", "hard")]
    assert [c.action_delay for c in levels] == [3, 6, 9]
    assert [c.observation_delay for c in levels] == [3, 6, 9]
    assert [c.reward_delay for c in levels] == [10, 20, 40]
    assert [c.action_sigma for c in levels] == [c.observation_sigma for c in levels]
    assert [c.action_sigma for c in levels] == [0.1, 0.3, 1.0]
    assert [c.dropped for c in levels] == [c.stuck for c in levels]
    assert [c.dropped for c in levels] == [(0.01, 1), (0.05, 5), (0.1, 10)]
    assert [c.repetition for c in levels] == [(1.0, 1), (1.0, 2), (1.0, 3)]
    assert [c.pole_length for c in levels] == [(0.9, 1.1), (0.7, 1.7), (0.5, 2.3)]
    assert [c.random_observations for c in levels] == [10, 20, 50]


@pytest.mark.parametrize("level", ["easy", "medium", "hard"])
def test_rwrl_presets_scale_the_challenge_to_gymnasium_s_cartpole(level) -> None:
    challenge, p = CHALLENGES[level], PRESETS[f"rwrl-{level}"]
    lo, hi = challenge.pole_length
    assert p.ranges == {"length": ((0.5 * lo, 0.5 * hi),)} and p.masspole_with_length
    sigma = challenge.observation_sigma  # x 2.4/1.8 on the cart, x 12 degrees on the pole
    expected = (sigma * 4 / 3, sigma * 4 / 3, sigma * 0.20944, sigma * 0.20944)
    assert p.obs_noise == pytest.approx(expected, rel=1e-3)
    assert p.action_noise == challenge.action_sigma  # a fraction of force_mag, as of [-1, 1]
    steps = (p.action_delay, p.obs_delay, p.reward_delay, p.action_repeat)
    assert steps == (challenge.action_delay, challenge.observation_delay,
                     challenge.reward_delay, challenge.repetition[1])  # fmt: skip
    assert (p.dropped_obs, p.dropped_steps) == challenge.dropped
    assert (p.stuck_obs, p.stuck_steps) == challenge.stuck
    assert p.sticky_actions == 0.0
    note = PRESET_NOTES[f"rwrl-{level}"]
    assert "Real-World RL suite" in note and "realworld_env.py:" in note and "cartpole.py:" in note


def test_rwrl_repetition_is_only_the_held_kind() -> None:
    held_sometimes = dataclasses.replace(CHALLENGES["easy"], repetition=(0.5, 2))
    with pytest.raises(UsageError, match=r"a probability of 0\.5 is not implemented"):
        preset_fields(held_sometimes)


def test_plain_data_of_a_perturbation_without_the_new_kinds_is_unchanged() -> None:
    # benchmark stores key runs by their spec's data: a perturbation that leaves the later
    # fields at their defaults has the five keys it always had
    for name in ("nominal", "packer-random", "realworld-hard"):
        assert list(PRESETS[name].to_dict()) == [
            "name", "ranges", "obs_noise", "action_delay", "sticky_actions",
        ]  # fmt: skip
    data = Perturbation(obs_delay=2, stuck_obs=0.1).to_dict()
    assert (data["obs_delay"], data["stuck_obs"]) == (2, 0.1) and "stuck_steps" not in data


def test_the_new_kinds_compose_describe_and_strip_the_reward_delay() -> None:
    hard = PRESETS["rwrl-hard"]
    assert hard.describe() == (
        "obs noise sigma 1.333/1.333/0.2094/0.2094, dropped obs p 0.1 for 10 steps, stuck obs "
        "p 0.1 for 10 steps, obs delay 9, action delay 9, action repeat 3, action noise sigma "
        "1, reward delay 40, length U[0.25, 1.15], masspole follows length"
    )
    evaluated = hard.without_reward_delay()
    assert evaluated.reward_delay == 0 and evaluated.name == "rwrl-hard"
    assert evaluated.replace(reward_delay=40) == hard
    assert Perturbation(reward_delay=5).without_reward_delay().is_nominal
    p = hard.replace(obs_delay=0, action_repeat=1)
    assert p.name == "rwrl-hard+obs_delay+action_repeat"
    with pytest.raises(UsageError, match=r"masspole_with_length: .* needs a length range"):
        hard.replace(ranges={"length": None})
    only_physics = Perturbation(ranges={"length": (0.3, 0.9)}, masspole_with_length=True)
    assert only_physics.physics_only and not only_physics.is_nominal
    for kind in ({"dropped_obs": 0.1}, {"obs_delay": 1}, {"action_repeat": 2},
                 {"action_noise": 0.1}, {"reward_delay": 1}, {"stuck_obs": 0.1}):  # fmt: skip
        assert not Perturbation(**kind).physics_only
    assert Perturbation(dropped_steps=3, stuck_steps=2).is_nominal  # no probability: nothing


def test_the_pole_keeps_its_mass_per_length() -> None:
    assert with_pole_mass({"length": 0.25}, 0.1, 0.5) == {"length": 0.25, "masspole": 0.05}
    assert with_pole_mass({"length": 1.0, "force_mag": 3.0}, 0.3, 1.0)["masspole"] == 0.3
