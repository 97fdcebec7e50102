"""Named configurations with a slew angle (issue 16): the boom file's table form
``name = { angles_deg = [...], slew_deg = ... }`` beside the list form, validated once at the edge (docs/boom-file.md,
"Named configurations"), and the physics of a slewed configuration: on a rigid base under vertical gravity the turned
equilibrium is the unslewed one turned about the slew axis, so its modes are the unslewed ones."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from boompump import models
from boompump.boom.boomfile import load_boom, parse_boom
from boompump.errors import InputError

SPATIAL = models.path("boom40-spatial.toml").read_text(encoding="utf-8")
PLANAR = models.path("boom40.toml").read_text(encoding="utf-8")
M_FOLD = "m-fold = [60.0, -30.0, -30.0, -45.0, -45.0]"


def _with_configs(text: str, extra: str) -> str:
    assert M_FOLD in text
    return text.replace(M_FOLD, M_FOLD + "\n" + extra, 1)


def _boom(text: str):
    return parse_boom(tomllib.loads(text), name="test", source=text)


def _error(text: str) -> str:
    with pytest.raises(InputError) as exc:
        _boom(text)
    msg = str(exc.value)
    assert "\n" not in msg
    return msg


# ------------------------------------------------------------------------------------------------ parsing
def test_the_table_form_carries_angles_and_a_slew_and_the_list_form_is_unchanged():
    boom = _boom(_with_configs(SPATIAL, 'long-span-30 = { angles_deg = [0.0, 0.0, 0.0, 0.0, 0.0], slew_deg = 30.0 }\n'
                                        'reach-up = { angles_deg = [85.0, 0.0, 0.0, 0.0, 0.0] }\n'
                                        'm-fold-back = { angles_deg = [60.0, -30.0, -30.0, -45.0, -45.0], '
                                        'slew_deg = -150 }'))
    assert boom.configurations["long-span-30"] == boom.configurations["long-span"]
    np.testing.assert_array_equal(boom.angles("reach-up"), boom.angles("high-reach"))
    assert boom.slew_rad("long-span-30") == pytest.approx(math.radians(30.0), abs=0)
    assert boom.slew_rad("m-fold-back") == math.radians(-150.0)  # an integer is a number of degrees too
    assert boom.slew_rad("reach-up") == 0.0 and boom.slew_rad("long-span") == 0.0
    assert boom.slew_rad() == 0.0  # the default configuration (long-span)
    assert set(boom.configuration_slews_rad) == {"long-span-30", "m-fold-back"}
    with pytest.raises(InputError, match="unknown configuration 'nope'"):
        boom.slew_rad("nope")


def test_the_shipped_boom_files_parse_as_before():
    for name in ("boom40", "boom40-spatial"):
        boom = load_boom(name)
        assert set(boom.configurations) == {"long-span", "high-reach", "m-fold"}
        assert boom.configuration_slews_rad == {}
        assert all(boom.slew_rad(c) == 0.0 for c in boom.configurations)


def test_a_default_config_with_a_slew_is_the_default_slew():
    text = _with_configs(SPATIAL, 'long-span-30 = { angles_deg = [0.0, 0.0, 0.0, 0.0, 0.0], slew_deg = 30.0 }')
    text = text.replace('default_config = "long-span"', 'default_config = "long-span-30"')
    assert _boom(text).slew_rad() == pytest.approx(math.radians(30.0))


# ------------------------------------------------------------------------------------------------ validation
@pytest.mark.parametrize("entry, expected", [
    ('ls = { angles_deg = [0.0, 0.0, 0.0, 0.0, 0.0], slew_deg = 190.0 }',
     "configurations.ls.slew_deg: 190 deg is outside the slew range [-182.5, 182.5] deg ([slew] angle_limits_deg)"),
    ('ls = { angles_deg = [0.0, 0.0, 0.0, 0.0, 0.0], slew_deg = -183 }',
     "configurations.ls.slew_deg: -183 deg is outside the slew range"),
    ('ls = { angles_deg = [0.0, 0.0, 0.0, 0.0, 0.0], slew_deg = "30" }', "configurations.ls.slew_deg: must be a number"),
    ('ls = { angles_deg = [0.0, 0.0, 0.0, 0.0, 0.0], slew_deg = nan }', "configurations.ls.slew_deg: must be a number"),
    ('ls = { angles_deg = [0.0, 0.0, 0.0, 0.0], slew_deg = 30.0 }',
     "configurations.ls.angles_deg: must be a list of 5 finite numbers"),
    ('ls = { slew_deg = 30.0 }', "configurations.ls.angles_deg: missing"),
    ('ls = { angles_deg = [0.0, 0.0, 0.0, 0.0, 0.0], slew = 30.0 }',
     "configurations.ls.slew: unknown key (did you mean 'slew_deg'?"),
    ('ls = "long-span"', "configurations.ls: must be a list of 5 joint angles (deg) or a table"),
    ('ls = { angles_deg = [0.0, 0.0, 0.0, 0.0, 95.0], slew_deg = 30.0 }',
     "configurations.ls[4]: joint4 angle 95.00 deg is outside its limits"),
])
def test_a_bad_configuration_is_one_line_naming_the_field(entry, expected):
    assert _error(_with_configs(SPATIAL, entry)).startswith(expected)


def test_the_slew_range_is_the_boom_files_own():
    text = _with_configs(SPATIAL, 'ls = { angles_deg = [0.0, 0.0, 0.0, 0.0, 0.0], slew_deg = 100.0 }')
    assert _boom(text).slew_rad("ls") == pytest.approx(math.radians(100.0))
    narrow = text.replace("angle_limits_deg = [-182.5, 182.5]", "angle_limits_deg = [-90.0, 90.0]")
    assert _error(narrow) == ("configurations.ls.slew_deg: 100 deg is outside the slew range [-90, 90] deg ([slew] "
                              "angle_limits_deg)")


def test_a_slew_on_a_planar_boom_is_refused_in_one_line():
    text = PLANAR.replace("[configurations]\n", "[configurations]\n"
                          "ls30 = { angles_deg = [0.0, 0.0, 0.0, 0.0, 0.0], slew_deg = 30.0 }\n", 1)
    assert _error(text) == ("configurations.ls30.slew_deg: a slew angle needs a spatial boom (planar = false, with a "
                            "[slew] table); this boom is planar")
    # the table form without a slew is a planar boom's configuration like any other
    plain = PLANAR.replace("[configurations]\n", "[configurations]\nls = { angles_deg = [0.0, 0.0, 0.0, 0.0, 0.0] }\n", 1)
    boom = _boom(plain)
    assert boom.configurations["ls"] == boom.configurations["long-span"] and boom.slew_rad("ls") == 0.0


def test_a_slew_on_a_fixed_turret_is_refused_in_one_line():
    start, end = SPATIAL.index("[slew]\n"), SPATIAL.index("max_acceleration_deg_s2 = 5.0\n")
    fixed = SPATIAL[:start] + SPATIAL[end + len("max_acceleration_deg_s2 = 5.0\n"):]
    assert _boom(fixed).spatial.slew is None
    text = _with_configs(fixed, 'ls = { angles_deg = [0.0, 0.0, 0.0, 0.0, 0.0], slew_deg = 10.0 }')
    assert _error(text) == ("configurations.ls.slew_deg: the turret is fixed (no [slew] table); a slew angle needs a "
                            "slew drive")


def test_the_command_line_exits_2_with_one_line(tmp_path, capsys):
    from boompump.cli import main

    bad = tmp_path / "bad.toml"
    bad.write_text(_with_configs(SPATIAL, 'ls = { angles_deg = [0.0, 0.0, 0.0, 0.0, 0.0], slew_deg = 200.0 }'),
                   encoding="utf-8")
    assert main(["sweep", "--boom", str(bad), "--configs", "ls", "--frequencies", "0.4:0.4:0.1",
                 "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == ("boompump sweep: error: bad.toml: configurations.ls.slew_deg: 200 deg is outside the slew range "
                   "[-182.5, 182.5] deg ([slew] angle_limits_deg)")
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------------------------------------ the physics
def _slewed(boom, config: str):
    from boompump.boom.physics import BoomPhysics
    from boompump.studies.sweep.linear_engine import set_slew

    physics = BoomPhysics(boom, config)
    set_slew(physics, boom.slew_rad(config))
    return physics


def test_a_slewed_configuration_is_the_unslewed_equilibrium_turned_and_has_its_modes():
    """m-fold at slew 0 and at 30 deg (its table form): the turret stands at 30 deg with no drive torque, every tip
    is the unslewed one turned by Rz(30 deg), the boom is at rest (no generalised force left), and the modes'
    frequencies, damping ratios and kinds are the unslewed ones (the linearisation is by finite differences: ~1e-9)."""
    import mujoco

    from boompump.boom.modal import modes

    boom = _boom(_with_configs(SPATIAL, 'm-fold-30 = { angles_deg = [60.0, -30.0, -30.0, -45.0, -45.0], '
                                        'slew_deg = 30.0 }'))
    flat, turned = _slewed(boom, "m-fold"), _slewed(boom, "m-fold-30")
    assert flat.slew_angle_rad() == 0.0
    assert turned.slew_angle_rad() == pytest.approx(math.radians(30.0), abs=1e-15)
    assert abs(turned.slew_torque_nm()) < 1e-6
    c, s = math.cos(math.radians(30.0)), math.sin(math.radians(30.0))
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    m = turned.model
    for link in range(1, boom.n_links + 1):
        p0 = flat.data.site_xpos[flat.tip_site(link)]
        np.testing.assert_allclose(turned.data.site_xpos[turned.tip_site(link)], Rz @ p0, atol=1e-9)
    mujoco.mj_forward(m, turned.data)
    residual = turned.data.qfrc_passive + turned.data.qfrc_actuator - turned.data.qfrc_bias
    residual0 = flat.data.qfrc_passive + flat.data.qfrc_actuator - flat.data.qfrc_bias
    assert np.max(np.abs(residual)) < 1e-6 * max(1.0, np.max(np.abs(flat.data.qfrc_bias)))
    assert np.max(np.abs(residual - residual0)) < 1e-6
    a, b = modes(flat, 8), modes(turned, 8)
    np.testing.assert_allclose(b.frequencies_hz, a.frequencies_hz, rtol=1e-8)
    np.testing.assert_allclose(b.damping_ratios, a.damping_ratios, rtol=1e-6, atol=1e-9)
    assert list(b.kinds) == list(a.kinds)


def test_the_sweeps_linear_model_of_a_slewed_configuration_has_the_unslewed_frequencies():
    from boompump.studies.sweep.linear_engine import configuration_model

    boom = _boom(SPATIAL)
    flat = configuration_model(boom, (0.0, 0.0, 0.0, 0.0, 0.0))
    turned = configuration_model(boom, (0.0, 0.0, 0.0, 0.0, 0.0), slew_deg=-120.0)
    np.testing.assert_allclose(turned.natural_frequencies_hz, flat.natural_frequencies_hz, rtol=1e-8)
    assert turned.head_m == pytest.approx(flat.head_m, abs=1e-9)


def test_a_named_configurations_slew_reaches_the_physics():
    from boompump.boom.physics import BoomPhysics

    boom = _boom(_with_configs(SPATIAL, 'long-span-30 = { angles_deg = [0.0, 0.0, 0.0, 0.0, 0.0], slew_deg = 30.0 }'))
    physics = BoomPhysics(boom, "long-span-30")
    assert physics.slew_angle_rad() == pytest.approx(math.radians(30.0), abs=1e-12)
    assert physics.data.ctrl[physics.slew_actuator] == pytest.approx(math.radians(30.0), abs=1e-15)


def test_simulate_reads_the_slewed_boom_in_its_own_plane():
    """A co-simulation of a slewed named configuration (the pipe 0.35 m aside, so the boom also moves laterally)
    gives the unslewed one's read-outs: the tips' positions along the boom's plane (recorder: x along the slew
    command's plane), the tip placement and the section fatigue, within round-off. With the tips' horizontal positions
    along the world x axis (before), `simulate`'s horizontal RMS read 0.55 mm at slew 0 and 19.6 mm at 30 deg
    (long-span, centred pipe)."""
    import dataclasses

    from boompump.cosim import analysis
    from boompump.cosim.scenario import load_scenario
    from boompump.cosim.simulation import CoSimulation

    text = SPATIAL.replace("lateral_offset_m = 0.0 ", "lateral_offset_m = 0.35 ", 1)
    assert text != SPATIAL
    out = {}
    for slew in (0.0, 30.0):
        boom = _boom(_with_configs(text, f"ls = {{ angles_deg = [0.0, 0.0, 0.0, 0.0, 0.0], slew_deg = {slew} }}"))
        sc = dataclasses.replace(load_scenario("pumping"), duration_s=30.0, config="ls")
        res = CoSimulation(sc, boom=boom).run(progress=False)
        assert res.status == "complete"
        w = analysis.analysis_window(res)
        out[slew] = (res.signals, analysis.tip_placement(res, w), analysis.section_fatigue(res, w))
    (s0, p0, f0), (s1, p1, f1) = out[0.0], out[30.0]
    assert p0["tip_displacement_mm"]["horizontal_rms"] > 0.1  # the boom moves: there is something to compare
    for key, v in p0["tip_displacement_mm"].items():
        assert p1["tip_displacement_mm"][key] == pytest.approx(v, rel=1e-6, abs=1e-6), key
    for name in ("tip5_position", "tip3_position", "tip5_lateral_position", "tip5_acceleration"):
        np.testing.assert_allclose(s1[name], s0[name], rtol=0, atol=1e-7 * (1 + np.abs(s0[name]).max()), err_msg=name)
    assert np.abs(s0["tip5_lateral_position"] - s0["tip5_lateral_position"].mean()).max() > 1e-4  # lateral motion
    for name, r in f0["fatigue"].items():
        assert f1["fatigue"][name]["max_stress_range_mpa"] == pytest.approx(r["max_stress_range_mpa"], rel=1e-6)
