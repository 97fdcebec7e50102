"""Slew commands in scenarios (issue 16): the profiles, their checks, the built-in `slew` scenario's lateral
ring-down against the first lateral mode, energy on the undamped spatial boom, and the planar boom left alone.

The ring-down is fitted with `boompump.cosim.analysis.fit_ring_down` (least squares of two damped modes, started
from the first two lateral modes of `modes`) on the tip's lateral position from the slew's end to the run's end.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib

import numpy as np
import pytest

from boompump import models
from boompump.boom import modal
from boompump.boom.boomfile import load_boom, parse_boom
from boompump.boom.physics import BoomPhysics
from boompump.cosim.analysis import fit_ring_down
from boompump.cosim.recorder import LATERAL_SIGNALS, SLEW_SIGNALS
from boompump.cosim.results import summary
from boompump.cosim.scenario import load_scenario, parse_scenario
from boompump.cosim.simulation import CoSimulation
from boompump.cosim.slew import SlewMove, SlewSchedule, shortest_duration_s
from boompump.errors import InputError


@pytest.fixture(scope="module")
def spatial():
    return load_boom("boom40-spatial")


@pytest.fixture(scope="module")
def slew_run():
    """The built-in slew scenario (40 s: 30 deg trapezoidal from 1 to 8 s, then the ring-down), run once."""
    return CoSimulation(load_scenario("slew")).run(progress=False)


def sampled(schedule: SlewSchedule, t0: float, t1: float, dt: float = 1e-4):
    t = np.arange(t0, t1 + dt / 2, dt)
    u = np.array([schedule.command_at(x) for x in t])
    return t, u, np.gradient(u, dt), np.gradient(np.gradient(u, dt), dt)


# ----------------------------------------------------------------------------------------
# The profiles


@pytest.mark.parametrize("profile", ["minimum-jerk", "trapezoidal"])
def test_profiles_reach_the_target_exactly_within_the_drives_limits(spatial, profile):
    slew = spatial.spatial.slew
    vmax, amax = slew.max_rate_rad_s, slew.max_acceleration_rad_s2
    T = shortest_duration_s(math.radians(30.0), profile, vmax, amax)
    moves = [SlewMove(1.0, T, to_deg=30.0, profile=profile), SlewMove(1.0 + T + 2.0, 4.0, by_deg=-10.0, profile=profile)]
    sch = SlewSchedule(moves, slew)
    assert sch.command_at(0.5) == 0.0 and sch.command_at(1.0) == 0.0
    assert sch.command_at(1.0 + T) == math.radians(30.0) and sch.command_at(1.0 + T + 1.0) == math.radians(30.0)
    assert sch.final_rad == pytest.approx(math.radians(20.0), abs=1e-15)
    assert sch.command_at(1e3) == sch.final_rad
    t, u, rate, acc = sampled(sch, 0.0, 1.0 + T + 7.0)
    inner = (t > 1e-3) & (np.abs(t - 1.0) > 1e-3) & (np.abs(t - (1 + T)) > 1e-3)  # the trapezoid's kinks
    assert np.max(np.abs(rate)) <= vmax * (1 + 1e-4), (np.max(np.abs(rate)), vmax)
    assert np.max(np.abs(np.diff(u))) < vmax * 1e-4 * 1.001  # continuous
    kinks = np.zeros_like(t, dtype=bool)
    if profile == "trapezoidal":  # the acceleration steps: the finite differences straddle them
        ta = T - math.radians(30.0) / vmax
        for c in (1.0, 1.0 + ta, 1.0 + T - ta, 1.0 + T):
            kinks |= np.abs(t - c) < 3e-4
    peak_acc = np.max(np.abs(acc[inner & ~kinks & (t < 1.0 + T)]))
    assert peak_acc <= amax * (1 + 1e-3), (peak_acc, amax)
    # at the shortest duration the profile uses the limit it is bound by (not a loose check)
    bound = max(np.max(np.abs(rate)) / vmax, peak_acc / amax)
    assert bound > 0.99, bound


@pytest.mark.parametrize("profile, shortest", [("minimum-jerk", 9.375), ("trapezoidal", 6.2)])
def test_a_move_too_fast_for_the_limits_is_refused_in_one_line(spatial, profile, shortest):
    """30 deg at 6 deg/s, 5 deg/s^2: minimum-jerk needs 1.875 x 30/6 = 9.375 s (the rate), the trapezoid
    30/6 + 6/5 = 6.2 s."""
    slew = spatial.spatial.slew
    assert shortest_duration_s(math.radians(30.0), profile, slew.max_rate_rad_s,
                               slew.max_acceleration_rad_s2) == pytest.approx(shortest)
    SlewSchedule([SlewMove(0.0, shortest, to_deg=30.0, profile=profile)], slew)  # just possible
    with pytest.raises(InputError, match=rf"^slews\[0\]\.duration_s: {0.99 * shortest:g} s is too short .* needs at "
                                         rf"least {shortest:g} s$"):
        SlewSchedule([SlewMove(0.0, 0.99 * shortest, to_deg=30.0, profile=profile)], slew)
    # and before the run, from a scenario file
    text = (f'boom = "boom40-spatial"\nconfig = "long-span"\nduration_s = 20.0\n[[slews]]\nstart_s = 1.0\n'
            f'duration_s = {0.9 * shortest}\nby_deg = -30.0\nprofile = "{profile}"\n')
    with pytest.raises(InputError, match=r"^slews\[0\]\.duration_s: .*too short") as exc:
        CoSimulation(parse_scenario(tomllib.loads(text), source=text))
    assert "\n" not in str(exc.value)


def test_a_short_small_trapezoid_never_reaches_full_rate(spatial):
    slew = spatial.spatial.slew
    amax = slew.max_acceleration_rad_s2
    d = 0.5 * slew.max_rate_rad_s**2 / amax  # below v^2/a: a triangle at best
    T = shortest_duration_s(d, "trapezoidal", slew.max_rate_rad_s, amax)
    assert T == pytest.approx(2 * math.sqrt(d / amax))
    sch = SlewSchedule([SlewMove(0.0, T, to_deg=math.degrees(d), profile="trapezoidal")], slew)
    assert sch.command_at(T / 2) == pytest.approx(d / 2, rel=1e-9)
    assert sch.command_at(T) == math.radians(math.degrees(d))


BASE = 'boom = "boom40-spatial"\nconfig = "long-span"\nduration_s = 20.0\n'


@pytest.mark.parametrize("slews, message", [
    ("[[slews]]\nstart_s = 1.0\nduration_s = 10.0\n", r"^slews\[0\]: give exactly one of to_deg, by_deg$"),
    ("[[slews]]\nstart_s = 1.0\nduration_s = 10.0\nto_deg = 5.0\nby_deg = 5.0\n", r"^slews\[0\]: give exactly one"),
    ("[[slews]]\nstart_s = 1.0\nduration_s = 10.0\nto_deg = 5.0\nprofile = \"s-curve\"\n",
     r"^slews\[0\]\.profile: must be one of minimum-jerk, trapezoidal, got 's-curve'$"),
    ("[[slews]]\nstart_s = 1.0\nduration_s = 10.0\nto_deg = 5.0\nprofle = \"trapezoidal\"\n",
     r"^slews\[0\]\.profle: unknown key \(did you mean 'profile'\?"),
    ("[[slews]]\nstart_s = 1.0\nduration_s = -1.0\nto_deg = 5.0\n", r"^slews\[0\]\.duration_s: must be a positive"),
    ("[[slews]]\nstart_s = 1.0\nduration_s = 10.0\nto_deg = \"30\"\n", r"^slews\[0\]\.to_deg: must be a number"),
    ("[[slews]]\nstart_s = 1.0\nduration_s = 10.0\nto_deg = 5.0\n[[slews]]\nstart_s = 5.0\nduration_s = 10.0\n"
     "to_deg = 0.0\n", r"^slews: slew starting at 5 s overlaps the previous one \(ends at 11 s\)$"),
    ("slews = 3\n", r"^slews: must be an array of tables"),
])
def test_slew_keys_are_validated_at_the_edge(tmp_path, slews, message):
    f = tmp_path / "s.scenario.toml"
    f.write_text(BASE + slews)
    with pytest.raises(InputError, match=r"^s.scenario.toml: " + message[1:]) as exc:
        load_scenario(f)
    assert "\n" not in str(exc.value)


def test_a_target_outside_the_slew_range_and_slews_on_a_planar_boom_are_refused():
    text = BASE + "[[slews]]\nstart_s = 1.0\nduration_s = 100.0\nto_deg = 120.0\n[[slews]]\nstart_s = 200.0\n" \
                  "duration_s = 100.0\nby_deg = 90.0\n"
    with pytest.raises(InputError, match=r"^slews\[1\]\.by_deg: the target 210 deg is outside the slew range "
                                         r"\[-182\.5, 182\.5\] deg"):
        CoSimulation(parse_scenario(tomllib.loads(text)))
    text = text.replace("boom40-spatial", "boom40")
    with pytest.raises(InputError, match=r"^slews: the boom 'boom40' has no slew drive \(a spatial boom") as exc:
        CoSimulation(parse_scenario(tomllib.loads(text)))
    assert "\n" not in str(exc.value)


# ----------------------------------------------------------------------------------------
# The built-in slew scenario: the lateral ring-down


def test_slew_ring_down_oscillates_at_the_first_lateral_mode_with_its_damping(slew_run, spatial):
    res = slew_run
    assert res.status == "complete"
    sc = res.scenario
    assert sc.boom == "boom40-spatial" and sc.pump is None and sc.slews[0].to_deg == 30.0
    md = modal.modes(BoomPhysics(spatial, sc.config), 8)
    lateral = [(f, z) for f, z, k in zip(md.frequencies_hz, md.damping_ratios, md.kinds) if k == "lateral"]
    (f1, z1), (f2, z2) = lateral[:2]
    sig, t = res.signals, res.time_s
    stop = sc.slews[0].start_s + sc.slews[0].duration_s
    assert np.all(sig["slew_angle_command"][t >= stop] == math.radians(30.0))
    w = t >= stop
    y = sig["tip5_lateral_position"][w]
    assert 0.5 < np.max(np.abs(y)) < 10.0  # a real swing, about the commanded plane
    f_fit, z_fit, _, _ = fit_ring_down(t[w], y, [f1, f2], [z1, z2])
    assert abs(f_fit / f1 - 1) < 0.02, (f_fit, f1)
    assert abs(z_fit / z1 - 1) < 0.20, (z_fit, z1)
    # the turret follows the command; its last 10 s swing about 30 deg
    assert abs(np.degrees(np.mean(sig["slew_angle"][t >= t[-1] - 10.0])) - 30.0) < 0.5


def test_slew_results_signals_and_summary(slew_run, tmp_path):
    res = slew_run
    for name in LATERAL_SIGNALS + SLEW_SIGNALS:
        assert res.signals[name].shape == res.time_s.shape, name
    # the slew torque is the servo's k (u - psi) - c psi' as recorded (psi' by differences)
    slew = load_boom("boom40-spatial").spatial.slew
    u, psi, tq = (res.signals[k] for k in ("slew_angle_command", "slew_angle", "slew_torque"))
    late = res.time_s > 10.0
    spring = slew.stiffness_Nm_per_rad * (u - psi) - slew.damping_Nms_per_rad * np.gradient(psi, res.time_s)
    assert np.sqrt(np.mean((tq - spring)[late] ** 2)) < 0.05 * np.sqrt(np.mean(tq[late] ** 2))
    s = summary(res)
    last = res.time_s >= res.time_s[-1] - 10.0
    assert s["tip_lateral_residual_rms_mm"] == pytest.approx(
        1e3 * np.sqrt(np.mean(res.signals["tip5_lateral_position"][last] ** 2)))
    assert s["tip_lateral_residual_window_s"] == [30.0, 40.0]
    assert s["tip_lateral_acceleration_rms_m_s2"] > 0.1
    ds = res.to_xarray()
    assert ds.slew_torque.attrs["units"] == "N m" and ds.tip5_lateral_acceleration.dims == ("time",)


def test_planar_runs_have_no_slew_or_lateral_signals():
    sc = dataclasses.replace(load_scenario("movement"), duration_s=1.0, movements=())
    res = CoSimulation(sc).run(progress=False)
    assert not set(res.signals) & set(LATERAL_SIGNALS + SLEW_SIGNALS)
    assert not any("lateral" in k for k in summary(res))


# ----------------------------------------------------------------------------------------
# Energy


def test_energy_is_conserved_after_a_slew_undamped_without_gravity():
    """boom40-spatial with every damping off (Rayleigh, joint dampers, the slew drive's), no gravity: a 3 deg
    trapezoidal slew in 2 s driven through `SlewSchedule` at the 20 ms coupling step, then the command held: the
    total energy (kinetic, hinge springs, oil columns, the slew spring k (u - psi)^2 / 2) within 0.5 % over 60 s."""
    data = tomllib.loads(models.path("boom40-spatial.toml").read_text())
    data = copy.deepcopy(data)
    data["damping"]["alpha_per_s"] = data["damping"]["beta_s"] = 0.0
    for j in data["joints"]:
        j["damper_Nms_per_rad"] = 0.0
    data["slew"]["damping_Nms_per_rad"] = 0.0
    boom = parse_boom(data)
    physics = BoomPhysics(boom, "long-span", gravity=False)
    sch = SlewSchedule([SlewMove(0.0, 2.0, to_deg=3.0, profile="trapezoidal")], boom.spatial.slew).bind(physics)
    for k in range(100):
        sch.apply(k * 0.02)
        physics.step(20)
    sch.apply(2.0)
    e0 = physics.total_energy_j()
    assert e0 > 1e3  # the slew left the boom swinging
    drift = []
    for _ in range(600):
        physics.step(100)
        drift.append(physics.total_energy_j() / e0 - 1)
    assert np.max(np.abs(drift)) < 0.005, np.max(np.abs(drift))
    assert abs(physics.slew_angle_rad() - math.radians(3.0)) < math.radians(3.0)
