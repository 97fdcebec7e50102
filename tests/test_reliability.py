"""Hostile inputs and faults, class by class: every bad input is one line and status 2, a run that cannot be written
is one line and status 1 with the previous results intact, nothing computed is lost to a bad output location, and
Ctrl-C keeps what was computed.

The output-location cases ask for an hour of simulated time: a command that ran before refusing would not finish
within the subprocess timeout, so these tests fail if the check comes after the computation.
"""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from boompump.cli import main

REPO = Path(__file__).resolve().parent.parent
QUICK = 60  # s: a refusal comes at once; a command that computed first would not end in this time


def run(*argv: str, timeout: float = QUICK) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "boompump", *argv], capture_output=True, text=True,
                          timeout=timeout, cwd=REPO)


def assert_one_line(r: subprocess.CompletedProcess, status: int, *words: str) -> None:
    assert r.returncode == status, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip() and "GLFW" not in ln and "warnings.warn" not in ln]
    assert len(lines) == 1, r.stderr
    for w in words:
        assert w in lines[0], (w, lines[0])


# ------------------------------------------------------------------------------------------ input files
CORRUPT = {
    "binary": bytes(range(256)) * 4,
    "utf16-no-bom": 'name = "x"\nduration_s = 4.0\n'.encode("utf-16-le"),
    "latin1": 'name = "Höhe"\nduration_s = 4.0\n'.encode("latin-1"),
    "empty-garbage": b"\x00\x00\x00",
}


def _commands_reading(path: Path, out: Path) -> dict[str, list[str]]:
    return {
        "boom": ["modes", "--boom", str(path)],
        "scenario": ["simulate", "--scenario", str(path), "--out", str(out)],
        "pump": ["pump", "--pump", str(path), "--duration", "1"],
    }


@pytest.mark.parametrize("kind", sorted(CORRUPT))
@pytest.mark.parametrize("which", ["boom", "scenario", "pump"])
def test_input_file_that_is_not_utf8_toml_is_one_line(tmp_path, kind, which):
    f = tmp_path / f"bad-{kind}.toml"
    f.write_bytes(CORRUPT[kind])
    r = run(*_commands_reading(f, tmp_path / "out")[which])
    assert_one_line(r, 2, f.name)


@pytest.mark.parametrize("which", ["boom", "scenario", "pump"])
def test_input_file_that_is_a_folder_is_one_line(tmp_path, which):
    d = tmp_path / "folder.toml"
    d.mkdir()
    r = run(*_commands_reading(d, tmp_path / "out")[which])
    assert_one_line(r, 2, "folder.toml")


def test_unreadable_input_file_is_one_line(tmp_path, monkeypatch, capsys):
    f = tmp_path / "locked.toml"
    f.write_text('name = "x"\nduration_s = 4.0\n', encoding="utf-8")

    def denied(self):
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(Path, "read_bytes", denied)
    assert main(["simulate", "--scenario", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "locked.toml" in err and "Permission denied" in err


def test_utf16_with_bom_and_non_ascii_names_run(tmp_path):
    f = tmp_path / "pumpversuch.toml"
    f.write_text('name = "Pumpversuch Höhe"  # Förderhöhe 40 m, 20 °C\nconfig = "long-span"\nduration_s = 2.0\n'
                 '[pump]\nstroke_frequency_hz = 0.4\n', encoding="utf-16")
    r = run("simulate", "--scenario", str(f), "--out", str(tmp_path / "out"), "--json", timeout=300)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["status"] == "complete"


# ------------------------------------------------------------------------------------------ output locations
def _long_simulate(out_args):
    return ["simulate", "--config", "long-span", "--duration", "3600", *out_args]


@pytest.mark.parametrize("case", ["out-is-file", "out-under-file", "out-name-too-long", "clip-is-folder",
                                  "clip-wrong-suffix", "clip-under-file"])
def test_simulate_checks_output_locations_before_the_run(tmp_path, case):
    f = tmp_path / "a-file"
    f.write_text("x")
    args = {"out-is-file": ["--out", str(f)],
            "out-under-file": ["--out", str(f / "results")],
            "out-name-too-long": ["--out", str(tmp_path / ("x" * 300))],
            "clip-is-folder": ["--out", str(tmp_path / "o"), "--clip", str(tmp_path)],
            "clip-wrong-suffix": ["--out", str(tmp_path / "o"), "--clip", str(tmp_path / "c.avi")],
            "clip-under-file": ["--out", str(tmp_path / "o"), "--clip", str(f / "c.mp4")]}[case]
    r = run(*_long_simulate(args))
    assert_one_line(r, 2, "--clip" if case.startswith("clip") else "--out")
    assert not (tmp_path / "o").exists()  # nothing created


@pytest.mark.parametrize("argv", [
    ["control-eval", "--controller", "lqg", "--duration", "3600", "--out", "{file}"],
    ["render", "--config", "long-span", "--duration", "3600", "--out", "{dir}"],
    ["render", "--config", "long-span", "--duration", "3600", "--out", "{file}/clip.mp4"],
    ["modes", "--plot", "{dir}"],
    ["pump", "--duration", "3600", "--plot", "{file}/p.png"],
    ["sweep", "--configs", "long-span", "--engine", "time", "--duration", "3600", "--out", "{file}"],
])
def test_every_command_checks_its_outputs_first(tmp_path, argv):
    f = tmp_path / "a-file"
    f.write_text("x")
    r = run(*[a.format(file=f, dir=tmp_path) for a in argv])
    assert_one_line(r, 2)


def test_write_fault_is_one_line_status_1_and_keeps_the_previous_results(tmp_path, monkeypatch, capsys):
    out = tmp_path / "out"
    argv = ["simulate", "--config", "long-span", "--duration", "2", "--out", str(out)]
    assert main(argv) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    import boompump.io

    monkeypatch.setattr(boompump.io.os, "fsync", full)
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "No space left on device" in err
    after = {p.name: p.read_bytes() for p in out.iterdir()}
    assert after == before  # every earlier file intact, no temporary file left


# ------------------------------------------------------------------------------------------ magnitudes
BOOM = (REPO / "models" / "boom40.toml").read_text(encoding="utf-8")


@pytest.mark.parametrize("old,new,field", [
    ("length_m = 9.6", "length_m = 1e308", "length_m"),
    ("EI_Nm2 = ", "EI_Nm2 = 1e308 # ", "EI_Nm2"),
    ("EI_Nm2 = ", "EI_Nm2 = 1e-3 # ", "EI_Nm2"),
    ("concrete_density_kg_m3 = 2400.0", "concrete_density_kg_m3 = 24.0", "concrete_density_kg_m3"),
])
def test_magnitudes_outside_physical_sense_are_refused_with_the_range(tmp_path, old, new, field):
    assert old in BOOM, old
    f = tmp_path / "boom.toml"
    f.write_text(BOOM.replace(old, new, 1), encoding="utf-8")
    r = run("modes", "--boom", str(f))
    assert_one_line(r, 2, field, "up to")


def test_equilibrium_that_does_not_converge_is_one_line(tmp_path, monkeypatch, capsys):
    from boompump.boom import physics

    monkeypatch.setattr(physics.BoomPhysics, "_residual", lambda self: physics.np.full(self.model.nv, 1e6))
    assert main(["modes", "--config", "long-span"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no static equilibrium" in err


# ------------------------------------------------------------------------------------------ Ctrl-C
def test_ctrl_c_keeps_what_was_computed(tmp_path, monkeypatch, capsys):
    from boompump.progress import ProgressBar

    def interrupt(self, t):
        if t > 3.0:
            raise KeyboardInterrupt

    monkeypatch.setattr(ProgressBar, "update", interrupt)
    out = tmp_path / "out"
    assert main(["simulate", "--config", "long-span", "--duration", "600", "--out", str(out), "--json"]) == 1
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["status"] == "interrupted" and 2.9 < summary["simulated_time_s"] < 3.2
    assert (out / "results.nc").exists() and not list(out.glob(".*.part"))


def test_ctrl_c_after_the_loop_is_marked_not_lost(monkeypatch):
    from boompump.cosim.scenario import scenario_from_options
    from boompump.cosim.simulation import CoSimulation

    def interrupt(self):
        raise KeyboardInterrupt

    monkeypatch.setattr(CoSimulation, "_final_frequencies_hz", interrupt)
    res = CoSimulation(scenario_from_options(None, "long-span", 0.4, 1.0)).run(progress=False)
    assert res.status == "interrupted" and len(res.time_s) == 51


# ------------------------------------------------------------------------------------------ smaller ones
def test_clip_fps_zero_is_refused_before_the_run(tmp_path):
    r = run("simulate", "--config", "long-span", "--duration", "3600", "--out", str(tmp_path / "o"),
            "--clip", str(tmp_path / "c.mp4"), "--fps", "0")
    assert_one_line(r, 2, "--fps")


def test_negative_first_angle_is_a_value(tmp_path):
    r = run("modes", "--angles", "-5,0,0,0,0", "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["config"]


def test_control_eval_refuses_a_stroke_rate_beyond_the_pump():
    r = run("control-eval", "--controller", "lqg", "--pump-frequency", "0.7")
    assert_one_line(r, 2, "--pump-frequency", "--pump high-output")


def test_misspelt_keys_are_named_with_a_suggestion(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('name = "x"\nconfig = "long-span"\nduration_s = 4.0\n[pump]\nstroke_frequncy_hz = 0.4\n')
    r = run("simulate", "--scenario", str(f), "--out", str(tmp_path / "o"))
    assert_one_line(r, 2, "pump.stroke_frequncy_hz", "stroke_frequency_hz", "docs/scenario-file.md")
    f.write_text('name = "x"\nconfg = "long-span"\nduration_s = 4.0\n')
    assert_one_line(run("simulate", "--scenario", str(f), "--out", str(tmp_path / "o")), 2, "'config'",
                    "docs/scenario-file.md")


def test_mp4_without_its_writer_gives_the_install_hint(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    assert main(["render", "--config", "long-span", "--duration", "1", "--out", str(tmp_path / "c.mp4")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and 'pip install "boompump[render]"' in err


def test_cli_version_suggestions_and_json_keys(tmp_path):
    r = run("--version")
    assert r.returncode == 0 and r.stdout.startswith("boompump ")
    assert_one_line(run("modes", "--confg", "long-span"), 2, "did you mean --config?")
    assert_one_line(run("simulat"), 2, "did you mean simulate?")
    for argv, keys in ((["describe", "--json"], ["links", "joints"]), (["modes", "--json"], ["frequencies_hz"]),
                       (["pump", "--duration", "3", "--json"], ["stroke_frequency_hz"]),
                       (["sweep", "--configs", "long-span", "--frequencies", "0.4:0.41:0.01", "--out",
                         str(tmp_path / "sw"), "--json"], ["configurations"])):
        r = run(*argv)
        data = json.loads(r.stdout)
        assert data["command"] == argv[0] and data["boompump_version"]
        assert all(k in data for k in keys)


def test_same_option_names_on_every_command():
    for command in ("simulate", "render", "control-eval"):
        text = run(command, "--help").stdout
        for option in ("--pump-frequency", "--pump ", "--boom"):
            assert option in text, (command, option)
    text = run("pump", "--help").stdout
    assert "--pump-frequency" in text and "--pump " in text
