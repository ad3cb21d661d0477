"""Pins of every built-in scenario id: each role's observation names and reward term names, and a
digest of each declared chart file (issue 23).

A scenario id promises its observations and rewards: the shipped checkpoints (their ``meta.json``
records the observation names) and every report name it. ``zipper_v1`` changed its observation
and its reward charts twice under the same id (the version history in :mod:`scenarios.zipper`);
from here on such a change fails this test. To change a scenario on purpose: give it a new id
(``name_vN+1``), say in its doc page's version history what changed, and pin the new id here
(keep the old id's pin while the old id is still served). A chart that is only monitored (not a
rule, not a default reward term, not observed) may be added under the same id, with a line in the
version history: every pinned chart, observation and term stays as it was.
"""

from __future__ import annotations

import hashlib
import sys

import pytest

import scenarios

#: scenario id -> role -> (observation names, reward term names), with the default params
PINS = {
    'overtaking_v0': {
        'ego': (
            [
                'margin[(other.x - ego.x) > 50]',
                'margin[right_lane.y_min < ego.y]',
                'margin[ego.y < right_lane.y_max]',
                'margin[(other.x - ego.x) > 0]',
                'margin[ego.y < left_lane.y_max]',
                'margin[(other.x - ego.x) < -50]',
                'ego.heading',
                'ego.v',
            ],
            ['overtaking', 'collision', 'offroad'],
        ),
        'other': (
            [
                'other.heading',
                'other.v',
            ],
            ['collision', 'offroad'],
        ),
    },
    'overtaking_oncoming_v0': {
        'ego': (
            [
                'margin[(other.x - ego.x) > 50]',
                'margin[right_lane.y_min < ego.y]',
                'margin[ego.y < right_lane.y_max]',
                'margin[(other.x - ego.x) > 0]',
                'margin[ego.y < left_lane.y_max]',
                'margin[(other.x - ego.x) < -50]',
                'margin[overlaps(ego, left_lane)]',
                'margin[(oncoming.x - ego.x) > (25 + (3 * (ego.v + oncoming.v)))]',
                'margin[(oncoming.x - ego.x) < -2]',
                'ego.heading',
                'ego.v',
            ],
            ['overtaking', 'overtaking_oncoming_rule', 'collision', 'offroad'],
        ),
        'other': (
            [
                'other.heading',
                'other.v',
            ],
            ['collision', 'offroad'],
        ),
        'oncoming': (
            [
                'oncoming.heading',
                'oncoming.v',
            ],
            ['collision', 'offroad'],
        ),
    },
    'zipper_v1': {
        'a': (
            [
                'margin[right_lane.y_min < a.y]',
                'margin[a.y < right_lane.y_max]',
                'margin[right_lane.y_min < c.y]',
                'margin[c.y < right_lane.y_max]',
                'margin[left_lane.y_min < b.y]',
                'margin[b.y < left_lane.y_max]',
                'margin[c.x < b.x]',
                'margin[b.x < a.x]',
                'margin[a.x < (works.x_min - 20)]',
                'margin[(a.x + 4) < works.x_min]',
                'margin[right_lane.y_min < b.y]',
                'margin[b.x < (a.x - 5)]',
                'margin[c.x < (b.x - 5)]',
                'margin[overlaps(a, works)]',
                'margin[overlaps(b, works)]',
                'margin[overlaps(c, works)]',
                'margin[overlaps(a, right_band)]',
                'margin[overlaps(b, right_band)]',
                'margin[overlaps(a, left_band)]',
                'margin[overlaps(b, left_band)]',
                'margin[(b.x - a.x) < 4.5]',
                'margin[((b.x - a.x) - 4.5) >= ((((a.v * 0.5) + 0.25) + (((a.v + 1) * (a.v + 1)) / 8)) - ((b.v * b.v) / 12))]',
                'margin[overlaps(c, right_band)]',
                'margin[overlaps(c, left_band)]',
                'margin[(c.x - a.x) < 4.5]',
                'margin[((c.x - a.x) - 4.5) >= ((((a.v * 0.5) + 0.25) + (((a.v + 1) * (a.v + 1)) / 8)) - ((c.v * c.v) / 12))]',
                'a.heading',
                'a.v',
                'a.lead_gap',
                'a.lead_closing',
                'a.adj_gap',
                'a.adj_closing',
                'a.merge_dy',
                'a.merge_vy',
            ],
            ['zipper_a', 'zipper_rule', 'zipper_safe_a', 'collision', 'offroad', 'blocked_area'],
        ),
        'b': (
            [
                'margin[right_lane.y_min < a.y]',
                'margin[a.y < right_lane.y_max]',
                'margin[right_lane.y_min < c.y]',
                'margin[c.y < right_lane.y_max]',
                'margin[left_lane.y_min < b.y]',
                'margin[b.y < left_lane.y_max]',
                'margin[c.x < b.x]',
                'margin[b.x < a.x]',
                'margin[a.x < (works.x_min - 20)]',
                'margin[right_lane.y_min < b.y]',
                'margin[(b.x + 4) < works.x_min]',
                'margin[b.x < (a.x - 5)]',
                'margin[c.x < (b.x - 5)]',
                'margin[overlaps(a, works)]',
                'margin[overlaps(b, works)]',
                'margin[overlaps(c, works)]',
                'b.heading',
                'b.v',
            ],
            ['zipper_b', 'zipper_rule', 'collision', 'offroad', 'blocked_area'],
        ),
        'c': (
            [
                'margin[right_lane.y_min < a.y]',
                'margin[a.y < right_lane.y_max]',
                'margin[right_lane.y_min < c.y]',
                'margin[c.y < right_lane.y_max]',
                'margin[left_lane.y_min < b.y]',
                'margin[b.y < left_lane.y_max]',
                'margin[c.x < b.x]',
                'margin[b.x < a.x]',
                'margin[a.x < (works.x_min - 20)]',
                'margin[(c.x + 4) < works.x_min]',
                'margin[right_lane.y_min < b.y]',
                'margin[b.x < (a.x - 5)]',
                'margin[c.x < (b.x - 5)]',
                'margin[overlaps(a, works)]',
                'margin[overlaps(b, works)]',
                'margin[overlaps(c, works)]',
                'margin[overlaps(c, right_band)]',
                'margin[overlaps(a, right_band)]',
                'margin[overlaps(c, left_band)]',
                'margin[overlaps(a, left_band)]',
                'margin[(a.x - c.x) < 4.5]',
                'margin[((a.x - c.x) - 4.5) >= ((((c.v * 0.5) + 0.25) + (((c.v + 1) * (c.v + 1)) / 8)) - ((a.v * a.v) / 12))]',
                'margin[overlaps(b, right_band)]',
                'margin[overlaps(b, left_band)]',
                'margin[(b.x - c.x) < 4.5]',
                'margin[((b.x - c.x) - 4.5) >= ((((c.v * 0.5) + 0.25) + (((c.v + 1) * (c.v + 1)) / 8)) - ((b.v * b.v) / 12))]',
                'c.heading',
                'c.v',
                'c.lead_gap',
                'c.lead_closing',
                'c.adj_gap',
                'c.adj_closing',
                'c.merge_dy',
                'c.merge_vy',
            ],
            ['zipper_c', 'zipper_rule', 'zipper_safe_c', 'collision', 'offroad', 'blocked_area'],
        ),
    },
}

#: scenario id -> declared chart name -> sha256 of its file (first 16 hex digits)
CHART_DIGESTS = {
    'overtaking_v0': {
        'overtaking': '6dfee3e019bd9179',
    },
    'overtaking_oncoming_v0': {
        'overtaking': '6dfee3e019bd9179',
        'overtaking_oncoming_rule': '4f1d7ed607b6aa57',
    },
    'zipper_v1': {
        'zipper_rule': '1abf78bdb4e47094',
        'zipper_script': 'af1fc9dc95cad57c',
        'zipper_safe_a': '5c73cc30e37637b8',
        'zipper_safe_c': 'aba624047ca89403',
        'zipper_flow_a': 'e4b34f60a07a17df',
        'zipper_flow_c': '07acfa6672008ecb',
    },
}

BUMP = "changed under the same id: bump the scenario's version (see this module's docstring)"


@pytest.mark.parametrize("sid", sorted(PINS))
def test_observation_and_reward_term_names_are_pinned(sid):
    sc = scenarios.get(sid)
    core = scenarios.make_batched(sid, 1)
    assert tuple(PINS[sid]) == sc.roles, f"{sid}: roles {BUMP}"
    for role, (obs, terms) in PINS[sid].items():
        assert list(core.observation_names(role)) == obs, f"{sid} {role}: observation names {BUMP}"
        assert list(core.term_names(role)) == terms, f"{sid} {role}: reward term names {BUMP}"


@pytest.mark.parametrize("sid", sorted(CHART_DIGESTS))
def test_chart_files_are_pinned(sid):
    sc = scenarios.get(sid)
    got = {n: hashlib.sha256(p.read_bytes()).hexdigest()[:16] for n, p in sc.chart_file_paths().items()}
    assert {n: got.get(n) for n in CHART_DIGESTS[sid]} == CHART_DIGESTS[sid], f"{sid}: chart files {BUMP}"
    # a chart added under the same id is only monitored (no default term, no observation: the test
    # above) and is named in the doc page's version history, so that a report's reader can tell
    history = (sc.__doc__ or sys.modules[sc.__module__].__doc__ or "").split("Version history", 1)[-1]
    for name in sorted(set(got) - set(CHART_DIGESTS[sid])):
        assert f"``{name}``" in history, f"{sid}: chart {name!r} added without a line in the version history"
        assert name not in sc.rule_charts and all(name not in cs for cs in sc.reward_charts.values()), (
            f"{sid}: the added chart {name!r} is a rule or default reward chart: {BUMP}")


def test_every_builtin_id_is_pinned():
    builtin = sorted(s for s, c in scenarios.REGISTRY.items() if c.__module__.startswith("scenarios."))
    assert builtin == sorted(PINS) == sorted(CHART_DIGESTS)
