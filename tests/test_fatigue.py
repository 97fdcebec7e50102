"""boompump.fatigue: rainflow counting against ASTM E1049-85 and the library, the EN 1993-1-9 curve's constants,
closed-form damage of sines on each slope, Miner's sum, γMf, exact periodic counting, the batch path, bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import rainflow

from boompump import fatigue
from boompump.errors import InputError

ASTM_LOADS = [-2, 1, -3, 5, -1, 3, -4, 4, -2]  # ASTM E1049-85 section 5.4.4, Fig. 6
ASTM_TABLE = {3: 0.5, 4: 1.5, 6: 0.5, 8: 1.0, 9: 0.5}  # range -> cycles, the standard's table


def _sine(range_mpa: float, f_hz: float, duration_s: float, per_cycle: int = 64) -> np.ndarray:
    """A sine of the given range, sampled at its peaks (per_cycle divisible by 4), from 0 to duration_s."""
    t = np.arange(round(duration_s * f_hz * per_cycle) + 1) / (f_hz * per_cycle)
    return 0.5 * range_mpa * np.sin(2.0 * np.pi * f_hz * t)


def _en_cycles(range_mpa: float, category: float, gamma_mf: float) -> float:
    """EN 1993-1-9 eq. 7.1/7.2 written out again from the standard's constants, for the closed forms."""
    r = gamma_mf * range_mpa
    sigma_d = (2.0 / 5.0) ** (1.0 / 3.0) * category
    sigma_l = (5.0 / 100.0) ** (1.0 / 5.0) * sigma_d
    if r >= sigma_d:
        return 2.0e6 * (category / r) ** 3
    if r >= sigma_l:
        return 5.0e6 * (sigma_d / r) ** 5
    return math.inf


def _as_dict(ranges, counts) -> dict[float, float]:
    return {float(r): float(c) for r, c in zip(ranges, counts)}


# ---------------------------------------------------------------------------------------------- counting
def test_astm_example_gives_the_standards_table():
    ranges, counts = fatigue.rainflow_cycles(ASTM_LOADS)
    assert _as_dict(ranges, counts) == {float(k): v for k, v in ASTM_TABLE.items()}
    assert counts.sum() == 4.0  # 0.5 + 1.5 + 0.5 + 1.0 + 0.5


def test_rainflow_cycles_equal_the_library_on_the_raw_history():
    """The numpy reversals handed to the library change nothing: plateaus, ties and short records included."""
    rng = np.random.default_rng(7)
    for _ in range(500):
        x = np.round(rng.normal(size=int(rng.integers(2, 60))) * 2.0)  # rounded: many plateaus and equal values
        ranges, counts = fatigue.rainflow_cycles(x)
        lib = [(r, c) for r, c in rainflow.count_cycles(x.tolist()) if r > 0]
        assert ranges.tolist() == [r for r, _ in lib] and counts.tolist() == [c for _, c in lib], x.tolist()


def test_numpy_reversals_are_the_librarys():
    """The reversals found with numpy (batch and single-signal paths) are exactly the library's own ``reversals``."""
    rng = np.random.default_rng(5)
    for _ in range(300):
        x = np.round(rng.normal(size=int(rng.integers(2, 50))) * 1.5)
        lib = [v for _, v in rainflow.reversals(x.tolist())]
        assert x[fatigue._reversal_mask(x[None, :])[0]].tolist() == lib, x.tolist()
        if len(set(x.tolist())) > 1:
            assert fatigue._reversals_1d(x) == lib, x.tolist()


def test_periodic_counting_equals_a_long_repetition_per_period():
    """One more period of a long repetition adds exactly the periodic count (the edge effects cancel), and the
    long record's counts per period tend to it; every periodic count is a whole number."""
    rng = np.random.default_rng(3)
    t = np.arange(96) / 96.0
    periods = [80.0 * np.sin(2 * np.pi * t) + 25.0 * np.sin(6 * np.pi * t + 0.4),  # smooth, a sub-cycle
               np.round(rng.normal(size=64) * 3.0)]  # rough, with ties
    periods += [np.round(rng.normal(size=int(rng.integers(3, 40))) * 3.0) for _ in range(30)]
    k = 12
    for p in periods:
        ranges, counts = fatigue.periodic_cycles(p)
        assert np.all(counts == np.round(counts)) and np.all(counts >= 1.0)
        long_k = _as_dict(*fatigue.rainflow_cycles(np.tile(p, k)))
        long_k1 = _as_dict(*fatigue.rainflow_cycles(np.tile(p, k + 1)))
        added = {r: long_k1[r] - long_k.get(r, 0.0) for r in long_k1 if long_k1[r] != long_k.get(r, 0.0)}
        assert added == _as_dict(ranges, counts), p.tolist()
        for r, c in zip(ranges, counts):
            assert abs(long_k.get(float(r), 0.0) / k - c) <= 1.0 / k + 1e-12  # the start-up residue


def test_batch_path_agrees_with_assess_periodic_row_by_row():
    rng = np.random.default_rng(11)
    t = np.arange(64) / 64.0
    rows = [a * np.sin(2 * np.pi * t + ph) + b * np.sin(4 * np.pi * t) for a, b, ph in rng.uniform(0, 90, (40, 3))]
    rows += [np.round(rng.normal(size=64) * 20.0) for _ in range(20)]
    rows += [np.full(64, 12.0), 5.0 * np.sin(2 * np.pi * t)]  # constant; below every cut-off
    x = np.array(rows)
    cats = rng.choice(fatigue.DETAIL_CATEGORIES_MPA, size=len(x)).astype(float)
    gams = rng.uniform(1.0, 1.35, len(x))
    periods = rng.uniform(2.0, 5.0, len(x))
    many = fatigue.assess_periodic_many(x, periods, cats, gams)
    for i in range(len(x)):
        one = fatigue.assess_periodic(x[i], float(periods[i]), float(cats[i]), float(gams[i]))
        assert many.max_stress_range_mpa[i] == one.max_stress_range_mpa
        assert many.damage_per_hour[i] == pytest.approx(one.damage_per_hour, rel=1e-12, abs=0.0)
        assert many.life_hours[i] == pytest.approx(one.life_hours, rel=1e-12)
        assert many.equivalent_stress_range_mpa[i] == pytest.approx(one.equivalent_stress_range_mpa, rel=1e-12)
    assert many.life_hours[-1] == math.inf and many.life_hours[-2] == math.inf
    assert many.max_stress_range_mpa[-2] == 0.0


# ---------------------------------------------------------------------------------------------- S-N curve
@pytest.mark.parametrize("category", fatigue.DETAIL_CATEGORIES_MPA)
def test_curve_constants(category):
    c = float(category)
    sigma_d, sigma_l = fatigue.D_RATIO * c, fatigue.L_RATIO * fatigue.D_RATIO * c
    assert round(fatigue.D_RATIO, 3) == 0.737 and round(fatigue.L_RATIO, 3) == 0.549
    assert fatigue.cycles_to_failure(c, c, 1.0) == pytest.approx(2.0e6, rel=1e-12)
    above = fatigue.cycles_to_failure(sigma_d * (1 + 1e-12), c, 1.0)
    below = fatigue.cycles_to_failure(sigma_d * (1 - 1e-12), c, 1.0)
    assert above == pytest.approx(5.0e6, rel=1e-9) and below == pytest.approx(5.0e6, rel=1e-9)  # continuous
    assert fatigue.cycles_to_failure(sigma_l, c, 1.0) == pytest.approx(1.0e8, rel=1e-9)
    assert fatigue.cycles_to_failure(sigma_l * (1 - 1e-9), c, 1.0) == math.inf  # cut-off
    n = fatigue.cycles_to_failure(np.array([2 * c, c, 0.0]), c, 1.0)
    assert n.tolist() == pytest.approx([2.0e6 / 8, 2.0e6, math.inf])


@pytest.mark.parametrize("range_mpa, slope", [(100.0, 3), (40.0, 5), (20.0, None)])
def test_sine_damage_is_the_closed_form_on_each_slope(range_mpa, slope):
    """Detail 71: ΔσD = 52.3 MPa, ΔσL = 28.7 MPa; 100 MPa is on the m = 3 slope, 40 on m = 5, 20 below the cut-off."""
    category, gamma_mf, f_hz, duration_s = 71.0, 1.0, 0.4, 1000.0
    sigma_d = fatigue.D_RATIO * category
    assert (slope == 3) == (range_mpa >= sigma_d)
    res = fatigue.assess(_sine(range_mpa, f_hz, duration_s), duration_s, category, gamma_mf)
    expected = f_hz * duration_s / _en_cycles(range_mpa, category, gamma_mf)  # n/N(Δσ), n = f·T
    if slope is None:
        assert expected == 0.0 and res.damage_per_hour == 0.0 and res.life_hours == math.inf
    else:
        assert res.damage_per_hour * duration_s / 3600.0 == pytest.approx(expected, rel=0.005)
        assert res.life_hours == pytest.approx(3600.0 / (f_hz * 3600.0) * _en_cycles(range_mpa, category, 1.0)
                                               / 3600.0, rel=0.005)
    assert res.max_stress_range_mpa == pytest.approx(range_mpa, rel=1e-12)
    per = fatigue.assess_periodic(_sine(range_mpa, f_hz, 1.0 / f_hz)[:-1], 1.0 / f_hz, category, gamma_mf)
    assert per.damage_per_hour == pytest.approx(expected * 3600.0 / duration_s, rel=1e-12)  # exact: one cycle


def test_two_level_blocks_obey_miners_sum():
    category, gamma_mf, f_hz = 56.0, 1.15, 0.5
    a, b = _sine(90.0, f_hz, 600.0), _sine(40.0, f_hz, 2400.0)  # m = 3 and m = 5 levels
    d_a = fatigue.assess(a, 600.0, category, gamma_mf).damage_per_hour * 600.0 / 3600.0
    d_b = fatigue.assess(b, 2400.0, category, gamma_mf).damage_per_hour * 2400.0 / 3600.0
    both = fatigue.assess(np.concatenate([a, b[1:]]), 3000.0, category, gamma_mf)
    assert both.damage_per_hour * 3000.0 / 3600.0 == pytest.approx(d_a + d_b, rel=0.005)
    # on counted cycles Miner's sum is exact
    expected = 300.0 / _en_cycles(90.0, category, gamma_mf) + 1200.0 / _en_cycles(40.0, category, gamma_mf)
    assert fatigue.miner_damage([90.0, 40.0], [300.0, 1200.0], category, gamma_mf) == pytest.approx(expected,
                                                                                                    rel=1e-12)


def test_gamma_mf_scales_damage_as_its_slope_power():
    x = _sine(150.0, 0.4, 500.0)
    d1 = fatigue.assess(x, 500.0, 71.0, 1.0).damage_per_hour
    d2 = fatigue.assess(x, 500.0, 71.0, 1.35).damage_per_hour
    assert d2 / d1 == pytest.approx(1.35 ** 3, rel=1e-12)  # 150 and 202 MPa both on the m = 3 slope
    y = _sine(36.0, 0.4, 500.0)  # detail 71: 36 and 39.6 MPa both on the m = 5 slope
    assert fatigue.assess(y, 500.0, 71.0, 1.1).damage_per_hour / fatigue.assess(y, 500.0, 71.0, 1.0) \
        .damage_per_hour == pytest.approx(1.1 ** 5, rel=1e-12)


def test_equivalent_range_definition():
    """A constant amplitude gives its own range on either slope; a spectrum gives N(γ·Δσ_E) = n_tot/D, whatever
    the window's length."""
    for r in (100.0, 40.0):
        res = fatigue.assess_periodic(_sine(r, 0.4, 2.5)[:-1], 2.5, 71.0, 1.2)
        assert res.equivalent_stress_range_mpa == pytest.approx(r, rel=1e-12)
    ranges, counts = np.array([90.0, 40.0, 10.0]), np.array([3.0, 50.0, 500.0])
    eq = fatigue.equivalent_stress_range(ranges, counts, 56.0, 1.1)
    d = fatigue.miner_damage(ranges, counts, 56.0, 1.1)
    assert fatigue.cycles_to_failure(eq, 56.0, 1.1) == pytest.approx(counts.sum() / d, rel=1e-9)
    assert fatigue.equivalent_stress_range(ranges, 4 * counts, 56.0, 1.1) == pytest.approx(eq, rel=1e-12)
    assert fatigue.equivalent_stress_range([10.0], [5.0], 56.0, 1.0) == 0.0


def test_histogram_and_json_record():
    res = fatigue.assess(np.concatenate([_sine(100.0, 0.5, 100.0), _sine(30.0, 0.5, 100.0)[1:]]), 200.0, 71, 1.0)
    assert res.histogram_edges_mpa[0] == 0.0 and res.histogram_edges_mpa[-1] == pytest.approx(100.0)
    assert res.histogram_cycles_per_hour.sum() == pytest.approx(res.cycles_per_hour)
    assert res.cycles_per_hour == pytest.approx(0.5 * 3600.0, rel=0.01)
    rec = res.to_dict()
    assert list(rec) == ["damage_per_hour", "life_hours", "equivalent_stress_range_mpa", "max_stress_range_mpa",
                         "detail_category_mpa"]
    assert rec["life_hours"] == pytest.approx(1.0 / rec["damage_per_hour"])
    none = fatigue.assess(_sine(10.0, 0.5, 100.0), 100.0, 71, 1.0).to_dict()
    assert none["life_hours"] is None and none["damage_per_hour"] == 0.0
    json.dumps(none, allow_nan=False)


# ---------------------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("call, field", [
    (lambda: fatigue.cycles_to_failure(50.0, 75, 1.0), "detail_category_mpa"),
    (lambda: fatigue.assess([0.0, 1.0], 1.0, 160.5, 1.0), "detail_category_mpa"),
    (lambda: fatigue.assess([0.0, 1.0], 1.0, True, 1.0), "detail_category_mpa"),
    (lambda: fatigue.assess_periodic([0.0, 1.0], 1.0, 71, 0.0), "gamma_mf"),
    (lambda: fatigue.cycles_to_failure(50.0, 71, -1.0), "gamma_mf"),
    (lambda: fatigue.cycles_to_failure(50.0, 71, float("nan")), "gamma_mf"),
    (lambda: fatigue.assess([0.0, 1.0, 2.0, float("nan")], 1.0, 71, 1.0), "stress_mpa"),
    (lambda: fatigue.periodic_cycles([0.0, float("inf")]), "stress_mpa"),
    (lambda: fatigue.assess([0.0, 1.0], 0.0, 71, 1.0), "duration_s"),
    (lambda: fatigue.assess_periodic_many(np.zeros((2, 8)), 1.0, [71, 72], 1.0), "category"),
    (lambda: fatigue.assess_periodic_many(np.zeros(8), 1.0, 71, 1.0), "stress_periods_mpa"),
])
def test_bad_input_is_one_line_naming_the_field(call, field):
    with pytest.raises(InputError) as err:
        call()
    msg = str(err.value)
    assert msg.startswith(field + ":") and "\n" not in msg


def test_error_messages_say_what_is_allowed():
    with pytest.raises(InputError, match=r"detail_category_mpa: must be an EN 1993-1-9 detail category "
                                         r"\(160, 140, .*, 36 MPa\), got 75"):
        fatigue.check_detail_category(75)
    with pytest.raises(InputError, match=r"hot_spots\[2\]\.gamma_mf: must be a finite number > 0"):
        fatigue.check_gamma_mf(0, "hot_spots[2].gamma_mf")
    with pytest.raises(InputError, match=r"stress_mpa: must be finite, got nan at sample 3"):
        fatigue.rainflow_cycles([0.0, 1.0, 2.0, float("nan")])
    assert fatigue.check_detail_category(np.float64(71.0)) == 71.0
