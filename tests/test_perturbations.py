"""Perturbation: validation, presets, composition, plain data; the draws it is defined by."""

from __future__ import annotations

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
)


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
    ]  # fmt: skip
    assert set(PRESET_NOTES) == set(PRESETS)
    assert PRESETS["nominal"].is_nominal and Perturbation().is_nominal
    assert len(set(PRESETS.values())) == 6 and Perturbation() in {PRESETS["nominal"]}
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
    assert len(set(SALTS.values())) == 3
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


@pytest.mark.parametrize("shape", [(4,), ()])
def test_a_block_of_draws_is_the_same_numbers_as_one_draw_at_a_time(shape) -> None:
    # the batched evaluator draws noise and sticky uniforms in blocks; the wrappers one by one
    for seed in range(20):
        block, steps = episode_generator(seed, "noise"), episode_generator(seed, "noise")
        n = 1 + seed * 7
        if shape:
            together = block.standard_normal((n, *shape))
            one_by_one = np.stack([steps.standard_normal(shape) for _ in range(n)])
        else:
            together = block.random(n)
            one_by_one = np.array([steps.random() for _ in range(n)])
        assert (together == one_by_one).all()
        assert block.random() == steps.random()  # and the streams go on alike
