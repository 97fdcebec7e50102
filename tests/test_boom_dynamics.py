"""Time-domain checks of the boom: energy balance, and free decay against the modal analysis (issue 2, item 4)."""

import mujoco
import numpy as np
import pytest
from scipy.signal import find_peaks

from boomfiles import boom40_with
from boompump.boom import modal
from boompump.boom.physics import BoomPhysics


def _displace_along_low_modes(physics: BoomPhysics, amplitude_rad: float = 2e-3, count: int = 4) -> None:
    """Start a free vibration: displace the boom along its first mode shapes and release it at rest.

    (The symplectic step's energy error in a mode is about ω·dt/2 of that mode's energy; a release that
    loads the 100-400 Hz hinge modes would measure the integrator there, not the boom's structural modes.)
    """
    md = modal.modes(physics, count)
    physics.data.qpos[:] += amplitude_rad * md.shapes.sum(axis=1)


def _released_from_tip_load(physics: BoomPhysics, force_n: float = 5e3) -> None:
    """The classic free vibration: deflect the boom statically by a vertical tip load, then release it at rest."""
    lin = modal.linearize(physics)
    m, d = physics.model, physics.data
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"{physics.boom.links[-1].name}_tip")
    jacp = np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jacp, None, site)
    d.qpos[:] += np.linalg.solve(lin.K, jacp.T @ np.array([0.0, 0.0, -force_n]))


@pytest.mark.slow
def test_undamped_free_vibration_conserves_energy_over_60_s():
    """Semi-implicit Euler keeps a bounded energy error of about ω·dt/2 of each mode's energy (no drift)."""
    boom = boom40_with(damping=False)
    physics = BoomPhysics(boom, "long-span", gravity=False)
    _released_from_tip_load(physics)
    dt = physics.model.opt.timestep
    e0 = physics.total_energy_j()
    assert e0 > 10.0  # a real vibration (tip amplitude ~ 8 cm), not a boom at rest
    energies = []
    for _ in range(int(60.0 / dt) // 200):
        physics.step(200)
        energies.append(physics.total_energy_j())
    drift = np.max(np.abs(np.array(energies) / e0 - 1))
    assert drift < 0.005, drift


def test_damped_energy_never_rises():
    boom = boom40_with()
    physics = BoomPhysics(boom, "long-span")
    e_rest = physics.total_energy_j()  # gravity, preloaded oil columns and hinge springs at equilibrium
    _displace_along_low_modes(physics)
    e = [physics.total_energy_j() - e_rest]
    for _ in range(4000):  # 2 s
        physics.step()
        e.append(physics.total_energy_j() - e_rest)
    rises = np.diff(e)
    assert e[-1] < 0.9 * e[0]  # the damping works
    assert np.max(rises) <= 1e-6 * e[0], np.max(rises) / e[0]  # and never feeds energy in


def _free_decay(physics: BoomPhysics, md: modal.Modes, mode: int, amplitude_rad: float = 2e-3):
    """Release the boom from its static equilibrium displaced along one mode shape and measure that mode's damped
    frequency (Hz) and damping ratio in the time domain (nonlinear MuJoCo steps, α M term included): the peaks of
    |tip-5 vertical displacement| over 12 periods (at most 30 s), log-linear fit of their decay."""
    q_eq = physics.data.qpos.copy()
    z_eq = physics.tip_position_m(5)[1]
    physics.data.qpos[:] = q_eq + amplitude_rad * md.shapes[:, mode]
    dt = physics.model.opt.timestep
    duration = min(12.0 / md.frequencies_hz[mode], 30.0)
    n = int(duration / dt)
    every = 4
    z = np.empty(n // every)
    for k in range(n // every):
        physics.step(every)
        z[k] = physics.tip_position_m(5)[1] - z_eq
    t = (np.arange(len(z)) + 1) * every * dt
    peaks, _ = find_peaks(np.abs(z))
    peaks = peaks[np.abs(z[peaks]) > 0.05 * np.abs(z).max()]
    slope = np.polyfit(t[peaks], np.log(np.abs(z[peaks])), 1)[0]
    f_time = 1.0 / (2 * np.mean(np.diff(t[peaks])))  # |z| peaks every half period
    return f_time, -slope / (2 * np.pi * f_time)


@pytest.mark.parametrize("mode", [0, 1])
def test_free_decay_matches_modal_frequency_and_damping(boom40, mode):
    """Time domain (nonlinear MuJoCo steps) vs frequency domain (eigenvalues of the linearisation)."""
    physics = BoomPhysics(boom40, "long-span")
    md = modal.modes(physics, 3)
    f, zeta = md.frequencies_hz[mode], md.damping_ratios[mode]
    f_time, zeta_time = _free_decay(physics, md, mode)
    assert abs(f_time / (f * np.sqrt(1 - zeta**2)) - 1) < 0.01, (f_time, f)
    assert abs(zeta_time / zeta - 1) < 0.05, (zeta_time, zeta)


def test_rayleigh_mass_term_damps_the_first_mode(boom40):
    """Without α the first mode's damping drops: the explicit αM term is really applied (and modelled).

    Free decays of the first long-span mode in the time domain, with the file's α and with α = 0: the measured
    damping ratios are the modal ones (each within 0.5 %; measured 1e-4), and their difference, the part that
    the explicit −α M q̇ of `BoomPhysics.step` adds, is the modal analysis's difference and α/(2ω) (1.20 of the
    1.48 %) within 0.5 % (measured 1e-4: the explicit term lags one 1 ms step, the fit samples every 4 ms)."""
    measured, predicted = [], []
    for boom in (boom40, boom40.with_damping(alpha_per_s=0.0)):
        physics = BoomPhysics(boom, "long-span")
        md = modal.modes(physics, 3)
        _, zeta_time = _free_decay(physics, md, 0)
        assert zeta_time == pytest.approx(md.damping_ratios[0], rel=0.005), (boom.damping.alpha_per_s, zeta_time,
                                                                             md.damping_ratios[0])
        measured.append(zeta_time)
        predicted.append(md.damping_ratios[0])
        if boom is boom40:
            f1 = md.frequencies_hz[0]
    expected = boom40.damping.alpha_per_s / (2 * 2 * np.pi * f1)  # α/(2ω) for a mass-proportional term
    assert abs((predicted[0] - predicted[1]) / expected - 1) < 0.005, (predicted, expected)
    assert abs((measured[0] - measured[1]) / (predicted[0] - predicted[1]) - 1) < 0.005, (measured, predicted)
    assert abs((measured[0] - measured[1]) / expected - 1) < 0.005, (measured, expected)
