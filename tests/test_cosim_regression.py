"""The co-simulation's numbers are bit-identical to those of the code before the package layout (issue 12).

A short run through every part of the loop (a movement while the pump ramps up and pumps, the recorder, the
sampled sensors; and an LQG with the harmonic cancellation sampled twice per coupling step) is hashed signal by
signal and compared with the hashes the previous code path printed on this machine kind (x86-64, mujoco 4.0.1),
one pair per kernel mode: with the numba kernels and in pure Python (``BOOMPUMP_NO_JIT=1``). A deliberate change of
the physics must update the hashes in the same commit and say why.
"""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np
import pytest

from boompump.cosim.scenario import load_scenario, scenario_from_options
from boompump.cosim.recorder import SECTION_SIGNALS
from boompump.cosim.simulation import CoSimulation
from boompump.pump._jit import JIT_ACTIVE

HASHES = {  # JIT_ACTIVE -> case -> sha256 of the signals
    # the compressible line's rest reference without the air's pole at -1 bar gauge (pump/line/kernel.py): m-fold, the
    # start of moving-pumping, has a slightly different reference (-2.74 instead of -2.82 bar at the top)
    # issue 14 item 3: the cylinders' chambers (beta(p), EI recalibrated, damping refitted), the proportional valves and
    # the chamber-pressure and valve-opening signals; with the compressible line as the default forcing (fe78cbc)
    True: {"moving-pumping": "aeb060fdd1e0bd986e80a446dc84ed9b8810b42f8008d177328608d481977d1c",
           "lqg": "c12db276fe2db6be526152766c8f36a9dde76266298295e00f19dd7a63ecfd14"},
    False: {"moving-pumping": "d184bb21f39d4d58470602fb7dcb75b3b8e806c804b0f56e8c22307234448172",
            "lqg": "c12db276fe2db6be526152766c8f36a9dde76266298295e00f19dd7a63ecfd14"},
}


def digest(results) -> str:
    """sha256 of every signal but the monitored sections' (derived from the state after the run, `boompump.boom.loads`;
    excluding them keeps the hashes a check that recording them leaves the simulation's own numbers untouched)."""
    h = hashlib.sha256()
    for name in sorted(set(results.signals) - set(SECTION_SIGNALS)):
        h.update(name.encode())
        h.update(np.ascontiguousarray(results.signals[name], dtype=np.float64).tobytes())
    h.update(np.asarray(results.time_s).tobytes())
    return h.hexdigest()


def test_moving_while_pumping_is_bit_identical():
    sc = dataclasses.replace(load_scenario("moving-pumping"), duration_s=20.0)
    sc = dataclasses.replace(sc, movements=(dataclasses.replace(sc.movements[0], start_s=2.0, duration_s=6.0),))
    res = CoSimulation(sc).run(progress=False)
    assert res.status == "complete"
    assert digest(res) == HASHES[JIT_ACTIVE]["moving-pumping"]


def test_controlled_run_is_bit_identical():
    from boompump.controllers import make_controller

    sc = scenario_from_options(None, "long-span", 0.47, 6.0, 60.0)
    boom = CoSimulation(sc).boom
    ctl = make_controller("lqg", boom, "long-span", scheduled=False, reject_harmonics=True)
    res = CoSimulation(sc, controller=ctl).run(progress=False)
    assert res.status == "complete"
    assert digest(res) == HASHES[JIT_ACTIVE]["lqg"]


def test_the_digest_sees_one_ulp():
    sc = scenario_from_options(None, "long-span", 0.40, 1.0, 60.0)
    res = CoSimulation(sc).run(progress=False)
    before = digest(res)
    res.signals["tip5_acceleration"][-1, 1] = np.nextafter(res.signals["tip5_acceleration"][-1, 1], np.inf)
    assert digest(res) != before
