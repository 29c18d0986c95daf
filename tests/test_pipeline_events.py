"""Gait events from vertical GRF: exact crossings of analytic signals, noise rejection, and the
bundled trials' strikes, toe offs, gait cycles and jump contact phases."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from biomech.io.external_loads import read_external_loads
from biomech.pipeline.events import contact_events, task_cycles, threshold_crossings
from biomech.report.cycles import cycle_curves, mean_and_spread, normalize_to_cycle
from conftest import DATA


def test_crossings_of_a_piecewise_linear_force_are_exact():
    # 0 N until 0.2 s, ramps to 800 N at 0.3 s, flat, ramps down to 0 at 0.9 s; threshold 20 N
    t = np.linspace(0.0, 1.2, 1201)
    f = np.interp(t, [0.0, 0.2, 0.3, 0.8, 0.9, 1.2], [0.0, 0.0, 800.0, 800.0, 0.0, 0.0])
    rises, falls, start = threshold_crossings(t, f, 20.0)
    assert not start
    np.testing.assert_allclose(rises, [0.2 + 0.1 * 20 / 800], atol=1e-12)
    np.testing.assert_allclose(falls, [0.9 - 0.1 * 20 / 800], atol=1e-12)


def test_short_blips_around_the_threshold_are_not_events():
    t = np.linspace(0.0, 1.0, 1001)
    f = np.where((t > 0.3) & (t < 0.7), 600.0, 0.0)
    f[100:103] = 30.0  # a 2 ms blip above 20 N in flight
    f[500:503] = 5.0  # a 2 ms dip below 20 N in stance
    rises, falls, _ = threshold_crossings(t, f, 20.0, min_duration=0.05)
    assert rises.size == 1 and falls.size == 1
    assert rises[0] == pytest.approx(0.3, abs=2e-3) and falls[0] == pytest.approx(0.7, abs=2e-3)


def _loads(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the Hamner GRF header miscounts its rows (documented)
        return read_external_loads(DATA / path)


def test_walking_events_alternate_and_make_one_cycle_in_the_window():
    loads = _loads("gait2392/subject01_walk1_grf.xml")
    events = {e.side: e for e in contact_events(loads)}
    r = events["r"]
    assert r.body == "calcn_r" and r.in_contact_at_start
    # right foot: off, strike, off, strike in time order
    seq = sorted([(x, "s") for x in r.foot_strike] + [(x, "o") for x in r.toe_off])
    assert "".join(k for _, k in seq) == "osos"
    _, cycles = task_cycles("walk", loads, 0.5, 2.0, side="r")
    assert len(cycles) == 1
    c = cycles[0]
    assert c.kind == "gait" and c.side == "r" and c.start == r.foot_strike[0] and c.end == r.foot_strike[1]
    stance = (c.toe_off - c.start) / (c.end - c.start)
    assert 0.55 < stance < 0.7  # walking: stance ~60 % of the cycle
    # the left foot's contralateral strike falls near mid-cycle
    left_strike = [x for x in events["l"].foot_strike if c.start < x < c.end][0]
    assert 0.4 < (left_strike - c.start) / (c.end - c.start) < 0.6


def test_running_cycles_have_a_flight_phase():
    loads = _loads("hamner/External_Loads.xml")
    _, cycles = task_cycles("run", loads, 1.0, 4.0, side="r")
    assert len(cycles) >= 3
    for c in cycles:
        stance = (c.toe_off - c.start) / (c.end - c.start)
        assert 0.25 < stance < 0.5  # running: stance well below half the cycle
        assert 0.6 < c.end - c.start < 0.8


def test_drop_jump_contact_phase_and_window_fallback():
    loads = _loads("opencap-dropjump/DJ1_external_loads.xml")
    _, cycles = task_cycles("jump", loads, 1.19, 2.29)
    assert [c.kind for c in cycles] == ["contact"]
    total = sum(F.force[:, 1] for F in loads.forces)
    first = loads.time[np.argmax(total > 20.0)]
    assert cycles[0].start == pytest.approx(first, abs=1e-3)
    assert 0.6 < cycles[0].end - cycles[0].start < 0.9
    _, cycles = task_cycles("jump", loads, 1.6, 1.9)  # inside the contact: no complete phase
    assert [(c.kind, c.start, c.end) for c in cycles] == [("window", 1.6, 1.9)]


def test_cycle_normalization_of_a_linear_signal_is_exact():
    t = np.linspace(0.0, 2.0, 61)
    y = np.column_stack([3.0 * t + 1.0, -t])
    n = normalize_to_cycle(t, y, 0.5, 1.5)
    grid = np.linspace(0.5, 1.5, 101)
    np.testing.assert_allclose(n, np.column_stack([3.0 * grid + 1.0, -grid]), atol=1e-12)
    assert np.isnan(normalize_to_cycle(t, y[:, 0], 1.5, 2.5)[-1])  # never extrapolated
    curves = cycle_curves(t, y[:, 0], [{"start": 0.0, "end": 1.0}, {"start": 1.0, "end": 2.0}])
    mean, sd = mean_and_spread(curves)
    np.testing.assert_allclose(mean, 3.0 * (np.linspace(0, 1, 101) + 0.5) + 1.0, atol=1e-12)
    np.testing.assert_allclose(sd, 1.5, atol=1e-12)
