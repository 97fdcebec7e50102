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
    # issue 15: the pipe crosses the joints through swivels, the line's pipe forces are held as 5 ms block means, the
    # estimator's disturbance intensities retuned (the lqg case); the pure-Python kernels' (BOOMPUMP_NO_JIT=1, 2.6 min)
    True: {"moving-pumping": "4803da57a3fb06db6d58fa09774268f95405001bdfd5fe63cf80337e1d23f2a3",
           "lqg": "960e4f87ca901f4be3044215364063c3b2d7dec0f517aab31a9d7af55f3bd0ef"},
    False: {"moving-pumping": "2a4b93c6ae7c329516515bae283e0187db7b5b7de3cd3caff70fbf27ab019f23",
            "lqg": "166c3ef06c9d47085912ff4634626d39636cac08ce0951b0426c3bdf872941a5"},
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
