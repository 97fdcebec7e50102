"""The boom command line: outputs, and one clear line with exit status 2 for every bad input."""

import json
import re
import subprocess
import sys

import pytest

from boompump import models
from boompump.cli import main


def _boom_file(tmp_path, edit):
    text = models.path("boom40.toml").read_text()
    path = tmp_path / "bad.toml"
    path.write_text(edit(text))
    return str(path)


def _run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_modes_json_and_plot(capsys, tmp_path):
    plot = tmp_path / "modes.png"
    rc, out, err = _run(capsys, "modes", "--config", "long-span", "--json", "--count", "3", "--plot", str(plot))
    assert rc == 0
    result = json.loads(out)
    assert len(result["frequencies_hz"]) == 3 and len(result["damping_ratios"]) == 3
    assert result["frequencies_hz"] == sorted(result["frequencies_hz"])
    assert plot.stat().st_size > 10_000 and plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.glob(".*part"))  # atomic write left no temporary file


def test_describe_json_has_the_promised_keys(capsys):
    rc, out, _ = _run(capsys, "describe", "--angles", "30,-20,-20,-30,-30", "--json")
    assert rc == 0
    d = json.loads(out)
    assert {"links", "joints", "lumped_masses", "base_height_m"} <= set(d)
    assert {"name", "length_m", "EI_Nm2", "mass_per_length_kg_m", "elements", "angle_rad"} <= set(d["links"][0])
    assert {"rotational_stiffness_Nm_per_rad"} <= set(d["joints"][0])
    assert {"link", "position_m", "mass_kg", "rot_inertia_kgm2"} <= set(d["lumped_masses"][0])
    assert d["links"][2]["angle_rad"] == pytest.approx(-10 * 3.141592653589793 / 180)


def test_empty_pipe_changes_the_mass(capsys):
    _, full, _ = _run(capsys, "describe", "--json")
    _, empty, _ = _run(capsys, "describe", "--json", "--empty")
    mu_full = json.loads(full)["links"][0]["mass_per_length_kg_m"]
    mu_empty = json.loads(empty)["links"][0]["mass_per_length_kg_m"]
    assert mu_full - mu_empty == pytest.approx(2400 * 3.141592653589793 * 0.125**2 / 4)


def test_identify_damping_reaches_its_targets(capsys):
    """The fit (α, β and the joint dampers over 8 targets in 3 poses: a least-squares compromise) reaches every
    target within 17 % and all of them within 8 % RMS (measured on the chamber model: worst -15.0 % on m-fold mode 2,
    +10.8 % on high-reach mode 1; RMS 7.4 %; before it -8.9 %, +8.6 %, 5.7 %), and the boom file holds the fitted
    values, rounded to 3 digits (<= 0.5 %)."""
    rc, out, _ = _run(capsys, "identify-damping", "--json")
    assert rc == 0
    fit = json.loads(out)
    assert fit["rms_relative_error"] < 0.08, fit["rms_relative_error"]
    for row in fit["targets"]:
        assert abs(row["achieved"] / row["target"] - 1) < 0.17, row
    # The boom file holds the fitted values (rounded to 3 digits; dampers that fit to ~0 are 0).
    from boompump.boom.boomfile import load_boom

    boom = load_boom()
    assert boom.damping.alpha_per_s == pytest.approx(fit["alpha_per_s"], rel=0.005)
    assert boom.damping.beta_s == pytest.approx(fit["beta_s"], rel=0.005)
    for joint in boom.joints:
        if joint.name in fit["joint_dampers_Nms_per_rad"]:
            assert joint.damper_Nms_per_rad == pytest.approx(fit["joint_dampers_Nms_per_rad"][joint.name], rel=0.005,
                                                             abs=1.0), joint.name


BAD = [
    (lambda t: t.replace("[[links]]", "[[links]\n", 1), r"malformed TOML"),
    (lambda t: re.sub(r"\[links\.section\][^\[]*?yield_strength_pa = [^\n]*\n", "", t.replace("EI_Nm2 = 1.0743e9", "", 1),
                      count=1), r"links\[0\]\.EI_Nm2: missing"),
    (lambda t: t.replace("flange_thickness_m = 0.0337", "flange_thickness_m = 0.05", 1),
     r"links\[0\]\.section: E·I = .* disagrees with EI_Nm2 = .* allowed 2 %"),
    (lambda t: t.replace("flange_thickness_m = 0.0337", "flange_thickness_m = 0.45", 1),
     r"links\[0\]\.section\.flange_thickness_m: two flanges of 0.45 m do not fit in the box's height 0.8 m"),
    (lambda t: t.replace("detail_category_mpa = 71", "detail_category_mpa = 75", 1),
     r"hot_spots\[0\]\.detail_category_mpa: 75 is not an EN 1993-1-9 detail category; allowed 160, 140"),
    (lambda t: t.replace("position_m = 4.8", "position_m = 14.8", 1),
     r"hot_spots\[2\]\.position_m: 14.8 m is past link 1's length; allowed 0..9.6 m"),
    (lambda t: t.replace("gamma_mf = 1.15", "gamma_mf = 0.0", 1), r"hot_spots\[0\]\.gamma_mf: must be a partial factor above 0"),
    (lambda t: t.replace("length_m = 9.6", "length_m = -9.6", 1), r"links\[0\]\.length_m: must be a positive number"),
    (lambda t: t.replace("EI_Nm2 = 5.912e8", "EI_Nm2 = nan", 1), r"links\[1\]\.EI_Nm2: must be a positive number"),
    (lambda t: t.replace("bore_m = 0.28", "bore_m = 0.15", 1), r"joints\[1\]\.cylinder\.rod_m: must be smaller"),
    (lambda t: t.replace("\nelements = 3", "\nelemnts = 3", 1), r"links\[0\]\.elemnts: unknown key"),
    (lambda t: t.replace("m-fold = [60.0", "m-fold = [95.0", 1), r"configurations\.m-fold\[0\]: joint0 angle 95\.00 deg is outside"),
    (lambda t: t.replace("stroke_m = 1.474", "stroke_m = 0.5", 1), r"joints\[0\]\.cylinder: the joint limits need pin lengths"),
]


@pytest.mark.parametrize("edit,message", BAD)
def test_bad_boom_file_is_one_line_and_status_2(capsys, tmp_path, edit, message):
    rc, out, err = _run(capsys, "modes", "--boom", _boom_file(tmp_path, edit))
    assert rc == 2
    assert len(err.strip().splitlines()) == 1, err
    assert re.search(message, err), err


@pytest.mark.parametrize(
    "argv,message",
    [
        (["modes", "--angles", "0,0,200,0,0"], r"--angles\[2\]: joint2 angle 200\.00 deg is outside its limits"),
        (["modes", "--angles", "0,nan,0,0,0"], r"--angles\[1\]: must be a finite number"),
        (["modes", "--angles", "0,0"], r"--angles: expected 5"),
        (["describe", "--config", "folded"], r"config: unknown configuration 'folded'"),
        (["modes", "--count", "0"], r"--count: must be a positive integer"),
        (["modes", "--boom", "/nonexistent/boom.toml"], r"--boom: no such boom file"),
    ],
)
def test_bad_command_line_is_one_line_and_status_2(capsys, argv, message):
    rc, out, err = _run(capsys, *argv)
    assert rc == 2
    assert len(err.strip().splitlines()) == 1, err
    assert re.search(message, err), err


def test_the_installed_command_prints_no_traceback():
    proc = subprocess.run([sys.executable, "-m", "boompump", "modes", "--angles", "0,0,200,0,0"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    proc = subprocess.run([sys.executable, "-m", "boompump", "modes", "--bogus"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1


def test_every_command_has_help():
    for cmd in ("describe", "modes", "identify-damping", "generate"):
        proc = subprocess.run([sys.executable, "-m", "boompump", cmd, "--help"], capture_output=True, text=True, timeout=120)
        assert proc.returncode == 0 and "usage" in proc.stdout


def test_determinism(capsys):
    _, a, _ = _run(capsys, "modes", "--config", "m-fold", "--json")
    _, b, _ = _run(capsys, "modes", "--config", "m-fold", "--json")
    assert a == b
