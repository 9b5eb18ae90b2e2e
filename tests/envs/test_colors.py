"""Colour rules over hundreds of seeds, and the CIEDE2000 table recomputed with colour-science (E4)."""

from __future__ import annotations

import collections
import warnings

import numpy as np
import pytest
from envs_helpers import active

from sold_envs.core import colors
from sold_envs.tasks.targets import Distinct, DistinctGroups, Specific, SpecificRelative

SEEDS = range(300)

# envs.md §2.2: ΔE00 to red, colour-science 0.4.7, D65; and the redness order from reddest.
SPEC_DELTA_E = [
    86.614, 48.681, 23.013, 53.599, 70.016, 47.082, 64.020, 0.0,
    33.756, 64.307, 33.400, 54.046, 82.867, 39.627, 42.590, 52.037,
]  # fmt: skip
SPEC_ORDER = [
    "red", "saddlebrown", "mediumvioletred", "orange", "thistle", "magenta", "darkkhaki", "darkslategray",
    "dodgerblue", "midnightblue", "mediumblue", "mediumturquoise", "yellow", "darkgreen", "mediumspringgreen", "lime",
]  # fmt: skip


def test_delta_e_table_recomputed_with_colour_science():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # colour-science warns that matplotlib is absent
        recomputed = colors.compute_delta_e_to_red(colors.PALETTE_RGB)
    np.testing.assert_allclose(recomputed, colors.DELTA_E_TO_RED, atol=5e-5)
    np.testing.assert_allclose(colors.DELTA_E_TO_RED, SPEC_DELTA_E, atol=1e-3)
    assert [colors.PALETTE[i].name for i in np.argsort(recomputed)] == SPEC_ORDER
    assert len(set(np.round(recomputed, 3))) == colors.NUM_COLORS  # no ties: the reddest is unique


def test_palette():
    assert colors.PALETTE[colors.RED] == ("red", (255, 0, 0))
    assert len({c.rgb255 for c in colors.PALETTE}) == 16
    assert colors.RED not in colors.NON_RED and len(colors.NON_RED) == 15


@pytest.mark.parametrize("env_id", ["SOLD/ReachSpecific-v0", "SOLD/PushSpecific-v0"])
def test_specific_through_the_env(make_env, env_id):
    env = make_env(env_id, fast_render=True)
    counts = collections.Counter()
    for seed in SEEDS:
        _, info = env.reset(seed=seed)
        idx = active(info, "object_color_idx")
        assert idx[0] == colors.RED
        assert colors.RED not in idx[1:]
        assert len(set(idx)) == len(idx)  # distinct by default (E3)
        np.testing.assert_allclose(active(info, "object_rgb"), colors.PALETTE_RGB[idx])
        counts.update(idx[1:].tolist())
    assert set(counts) == set(colors.NON_RED)  # every other colour shows up as a distractor


def test_specific_reference_draws_repeat_colours():
    rule, rng = Specific(distinct=False), np.random.default_rng(0)
    draws = [rule.assign(rng, 4) for _ in range(2000)]
    repeats = np.mean([len(set(d[1:])) < 4 for d in draws])
    assert all(d[0] == colors.RED and colors.RED not in d[1:] for d in draws)
    assert repeats == pytest.approx(1 - 15 * 14 * 13 * 12 / 15**4, abs=0.03)  # 35.3 % (envs.md §2.3)


def test_specific_relative_through_the_env(make_env):
    env = make_env("SOLD/ReachSpecificRelative-v0", fast_render=True)
    red_seen = 0
    for seed in SEEDS:
        _, info = env.reset(seed=seed)
        idx, delta = active(info, "object_color_idx"), active(info, "delta_e_to_red")
        np.testing.assert_array_equal(delta, colors.DELTA_E_TO_RED[idx])
        assert np.argmin(delta) == 0 and np.sum(delta == delta.min()) == 1
        assert len(set(idx)) == len(idx)
        red_seen += colors.RED in idx
    assert 0 < red_seen < len(SEEDS)  # red is possible but not forced


def test_specific_relative_rule_order():
    # The others keep their sampling order: with a seeded generator the drawn set is known.
    rng_a, rng_b = np.random.default_rng(4), np.random.default_rng(4)
    drawn = rng_a.choice(16, size=4, replace=False)
    assigned = SpecificRelative().assign(rng_b, 3)
    best = int(np.argmin(colors.DELTA_E_TO_RED[drawn]))
    assert assigned[0] == drawn[best]
    assert assigned[1:].tolist() == [c for i, c in enumerate(drawn) if i != best]


@pytest.mark.parametrize("env_id", ["SOLD/ReachDistinct-v0", "SOLD/PushDistinct-v0", "SOLD/PickDistinct-v0"])
def test_distinct_exactly_one_unique_colour(make_env, env_id):
    env = make_env(env_id, fast_render=True)
    for seed in SEEDS:
        _, info = env.reset(seed=seed)
        counts = collections.Counter(active(info, "object_color_idx").tolist())
        unique = [c for c, n in counts.items() if n == 1]
        assert unique == [info["object_color_idx"][0]]
        assert len(counts) == 2


def test_distinct_groups_counts(make_env):
    env = make_env("SOLD/ReachDistinctGroups-v0", fast_render=True)
    for seed in SEEDS:
        _, info = env.reset(seed=seed)
        idx = active(info, "object_color_idx").tolist()
        counts = collections.Counter(idx)
        assert sorted(counts.values()) == [1, 2, 2]
        assert counts[idx[0]] == 1
        assert idx[1] == idx[3] and idx[2] == idx[4]  # distractors alternate between the two colours


def test_rule_ranges():
    assert Specific.allowed_distractors == SpecificRelative.allowed_distractors == (0, 4)
    assert Distinct.default_distractors == (2, 4) and DistinctGroups.default_distractors == (4, 4)
