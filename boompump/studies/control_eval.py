"""Open loop against closed loop on the same scenario: what a controller achieves and what it costs.

`evaluate` designs the controller (`boompump.controllers.make_controller`), then runs the co-simulation twice on
the same pumping scenario, without and with it, and a free decay (the boom released from a static tip load of
10 kN, pump stopped) with each, and reports:

* ``first_mode_damping_ratio``: closed-loop, from the poles of the sampled linear model with the controller
  (`closed_loop_poles`; open loop from the same model without it; on a spatial boom the model the vertical
  controllers design on, `boompump.coupling.linear_model.vertical_submodel`, so f1 is the first vertical mode and
  ``--resonant`` pumps at it), and the free decay's fitted ratio
  (`boompump.cosim.analysis.fit_ring_down` on the tip's vertical position, NaN if the fit misses f1 by more than 30 %) as
  the nonlinear check;
* ``rms_reduction_db``: 20 log10 of the steady tip-5 acceleration RMS, open over closed loop (second half of the run);
  ``rms_reduction_in_band_db`` the same below ``CONTROL_BAND_HZ`` (4 Hz, the LQG's roll-off: the first three modes,
  where the cylinders can act; zero-phase 4th-order Butterworth). Since the pipe crosses the joints through swivels
  (issue 15) the changeover's pressure fronts load the elbow pairs at every joint and put a floor of 8-25 Hz tip
  acceleration (about 0.6-0.8 m/s² RMS at 50 Hz sampling, long-span) into every run that no cylinder-driven
  controller touches: the broadband figure is what an accelerometer reads, the in-band one what the controller does;
* ``settling_time_s``: free decay, until the tip-5 acceleration envelope stays under 5 % of its first peak;
* fatigue and placement (second half of the pumping runs): per monitored section the EN 1993-1-9 life open and
  closed loop (`boompump.cosim.analysis.section_fatigue`) and the life extension factor, closed over open-loop life
  (null where neither loop damages the section; null with the closed loop's life null where the closed loop
  takes every range below the cut-off); the tip's displacement RMS and peak to peak (mm), open and closed;
* actuator usage: peak cylinder force and peak stroke-rate flow (piston area × stroke rate) of each cylinder
  against its limits (the boom file's force limit, the valve's rated flow), the largest correction, and how many
  controller samples hit a limit.
"""

from __future__ import annotations

import tomllib

import numpy as np

from boompump.errors import InputError, RunIncomplete

TIP_LOAD_N = 1.0e4
CONTROL_BAND_HZ = 4.0  # the band of ``rms_reduction_in_band_db`` (module doc)


def _steady_rms(res, band_hz: float | None = None) -> float:
    """Tip-5 acceleration RMS over the run's second half, m/s² (below ``band_hz`` if given: zero-phase 4th-order
    Butterworth over the whole run first)."""
    from boompump.cosim.analysis import lowpass_tip_acceleration

    a = res.signals["tip5_acceleration"] if band_hz is None else lowpass_tip_acceleration(res, band_hz)
    keep = res.time_s >= 0.5 * res.time_s[-1]
    return float(np.sqrt((a[keep] ** 2).sum(axis=1).mean()))


def _free_decay(boom, config, controller, duration_s: float, noise):
    """The co-simulation `Results` of a release from a static 10 kN downward tip load (pump stopped, line full).

    The deflected pose is reached by a damped settle (8 s with the velocities relaxed each step), with the
    controller off; the controller starts at rest at the release, with the design equilibrium as its reference
    (a bumpless start would take the deflection for a sensor bias)."""
    from boompump.cosim.simulation import CoSimulation
    from boompump.cosim.scenario import parse_scenario

    text = f'name = "free-decay"\nconfig = "{config}"\nduration_s = {duration_s!r}\n'
    sc = parse_scenario(tomllib.loads(text), source=text)
    sim = CoSimulation(sc, boom=boom, controller=controller, noise=noise, controller_start="rest")
    ph = sim.physics
    # pre-load: the static deflection under the tip load, then release at t = 0
    m, d = ph.model, ph.data
    tip_body = m.site_bodyid[ph.tip_site(boom.n_links)]
    d.xfrc_applied[tip_body, 2] = -TIP_LOAD_N
    for _ in range(8000):
        ph.step(1)
        d.qvel[:] *= 0.99  # settle
    d.xfrc_applied[tip_body, 2] = 0.0
    res = sim.run(progress=False)
    _complete(res, f"the free decay {'with' if controller else 'without'} the controller")
    return res


def _complete(res, what: str) -> None:
    """Stop the study on a run that did not complete: Ctrl-C goes on as Ctrl-C, a divergence is one line."""
    if res.status == "interrupted":
        raise KeyboardInterrupt
    if res.status != "complete":
        raise RunIncomplete(f"{what} {res.status}")


def _fatigue_and_placement(open_loop, closed) -> dict:
    """The sections' lives and the tip placement of both pumping runs over their second halves (see the module doc)."""
    from boompump.cosim.analysis import section_fatigue, tip_placement

    half = {id(r): r.time_s >= 0.5 * r.time_s[-1] for r in (open_loop, closed)}
    out = {}
    for r, tag in ((open_loop, "_open_loop"), (closed, "")):
        tp = tip_placement(r, half[id(r)])
        out[f"tip_displacement_rms_mm{tag}"] = tp.get("tip_displacement_rms_mm")
        out[f"tip_displacement_peak_to_peak_mm{tag}"] = tp.get("tip_displacement_peak_to_peak_mm")
    fo, fc = section_fatigue(open_loop, half[id(open_loop)]), section_fatigue(closed, half[id(closed)])
    if not fo:
        return out
    sections = {}
    for name, o in fo["fatigue"].items():
        c = fc["fatigue"][name]
        d_o, d_c = o["damage_per_hour"], c["damage_per_hour"]
        factor = d_o / d_c if d_c > 0 else None  # d_c = 0: unlimited closed-loop life (or no damage at all)
        sections[name] = {"life_hours_open_loop": o["life_hours"], "life_hours": c["life_hours"],
                          "damage_per_hour_open_loop": d_o, "damage_per_hour": d_c, "life_extension_factor": factor,
                          "max_stress_range_mpa_open_loop": o["max_stress_range_mpa"],
                          "max_stress_range_mpa": c["max_stress_range_mpa"]}
    worst = fo["worst_section"]
    return out | {"fatigue": sections, "worst_section_open_loop": worst, "worst_section": fc["worst_section"],
                  "life_extension_factor_worst_section": sections[worst]["life_extension_factor"]}


def _settling_time(t, a, fraction=0.05) -> float:
    """The last time |a| exceeds ``fraction`` of its largest value in the first quarter of the record, s."""
    env = np.abs(a)
    peak = env[: max(len(env) // 4, 1)].max()
    above = np.nonzero(env > fraction * peak)[0]
    return float(t[above[-1]]) if len(above) else 0.0


def evaluate(controller_name: str, config: str | None = None, pump_frequency_hz: float | None = None,
             resonant: bool = False, duration_s: float = 60.0, boom=None, params: dict | None = None,
             noise="default", pipe_filled: bool | None = None, design_boom=None, pump_file: str | None = None) -> dict:
    """Open vs closed loop (see the module doc); returns the report and the four runs (open and closed loop,
    pumping and free decay).

    ``design_boom``: the boom the controller is designed for (default: the simulated one), to judge robustness to
    a model error (the simulated ``boom`` differs, e.g. an empty pipe or scaled mass and stiffness).
    ``pump_file``: a pump parameter file or shipped name; without it, ``resonant`` takes the high-output pump when
    the default pump cannot stroke at the first natural frequency (the report names the pump), and a
    ``pump_frequency_hz`` beyond the default pump's range is refused.
    """
    from boompump.boom.boomfile import load_boom
    from boompump.controllers import make_controller
    from boompump.controllers.base import closed_loop_poles, first_mode_damping, natural_frequencies_hz
    from boompump.cosim.simulation import CoSimulation
    from boompump.coupling.linear_model import linear_model, vertical_submodel
    from boompump.pump import config as pump_config
    from boompump.pump import oil_side
    from boompump.cosim.scenario import resolve_pump_file, scenario_from_options

    boom = boom or load_boom()
    if pipe_filled is not None:
        boom = boom.with_pipe(pipe_filled)
    config = config or boom.default_config
    if config not in boom.configurations:
        raise InputError(f"--config: unknown configuration {config!r}; known: {', '.join(boom.configurations)}")
    lin = linear_model(config, boom=boom)
    if controller_name != "lqg-lateral":  # a spatial boom: the cylinders' model, its first mode the first vertical
        lin = vertical_submodel(lin)
    f_open = natural_frequencies_hz(lin.A)
    if resonant:
        if pump_frequency_hz is not None:
            raise InputError("--resonant: give either --resonant or --pump-frequency, not both")
        pump_frequency_hz = float(f_open[0])
    f = 0.40 if pump_frequency_hz is None else float(pump_frequency_hz)
    if pump_file is not None:
        pump_file = resolve_pump_file(pump_file, "--pump")
    elif resonant and f > oil_side.max_stroke_frequency_hz(pump_config.load_pump()):
        pump_file = resolve_pump_file("high-output", "--pump")  # the default pump cannot stroke this fast
    sc = scenario_from_options(None, config, f, duration_s, pump_file=pump_file)
    params = dict(params or {})
    controller = make_controller(controller_name, design_boom or boom, config, **params)
    controller.reset(lin.y0)  # (a scheduled controller: the blend for this pose, before any run moves it)
    poles = closed_loop_poles(lin, controller)
    open_loop = CoSimulation(sc, boom=boom).run(progress=False)
    sim = CoSimulation(sc, boom=boom, controller=controller, noise=noise)
    closed = sim.run(progress=False)
    for r in (open_loop, closed):
        _complete(r, f"the {'closed' if r is closed else 'open'}-loop run")
    zeta_cl = first_mode_damping(poles, *f_open)
    zeta_ol = first_mode_damping(np.linalg.eigvals(lin.A), *f_open)
    rms_ol, rms_cl = _steady_rms(open_loop), _steady_rms(closed)
    band_ol, band_cl = _steady_rms(open_loop, CONTROL_BAND_HZ), _steady_rms(closed, CONTROL_BAND_HZ)
    decay_cl = _free_decay(boom, config, controller, 30.0, noise)
    decay_ol = _free_decay(boom, config, None, 30.0, None)
    t = decay_cl.time_s
    az_cl, az_ol = decay_cl.signals["tip5_acceleration"][:, 1], decay_ol.signals["tip5_acceleration"][:, 1]
    from boompump.cosim.analysis import fit_ring_down

    # the first mode's decay, fitted on the tip's vertical position (the accelerations are dominated by the higher
    # modes the release excites); a fit whose first frequency is not within 30 % of f1 did not find it: NaN
    z = decay_cl.signals["tip5_position"][:, 1]
    z = z - z[t >= t[-1] - 5.0].mean()
    keep = t > 0.3
    try:
        f_fit, zeta_fit = fit_ring_down(t[keep], z[keep], [f_open[0], f_open[1]], [0.3, 0.05])[:2]
        if abs(f_fit / f_open[0] - 1.0) > 0.3:
            zeta_fit = float("nan")
    except RuntimeError:
        zeta_fit = float("nan")
    report_fatigue = _fatigue_and_placement(open_loop, closed)
    joints = [boom.joints[j] for j in sim.physics.cylinder_joints]
    areas = np.array([j.cylinder.piston_area_m2 for j in joints])
    stroke = closed.signals["cylinder_stroke"]
    dt = closed.time_s[1] - closed.time_s[0]
    flow = np.abs(np.diff(stroke, axis=0)).max(axis=0) / dt * areas
    loop = sim.control_loop
    force = np.abs(closed.signals["cylinder_force"]).max(axis=0)
    report = {
        "controller": controller_name,
        "harmonic_cancellation": hasattr(controller, "stroke_clock"),
        "description": controller.description,
        "config": config,
        "pump_frequency_hz": f,
        "pump_file": pump_file,
        "natural_frequencies_hz": [float(x) for x in f_open],
        "first_mode_damping_ratio_open_loop": zeta_ol,
        "first_mode_damping_ratio": zeta_cl,
        "first_mode_damping_ratio_free_decay_fit": float(zeta_fit),
        "closed_loop_stable": bool(poles.real.max() < 0),
        "tip_acceleration_rms_open_loop_m_s2": rms_ol,
        "tip_acceleration_rms_m_s2": rms_cl,
        "rms_reduction_db": float(20 * np.log10(rms_ol / rms_cl)),
        "control_band_hz": CONTROL_BAND_HZ,
        "tip_acceleration_rms_in_band_open_loop_m_s2": band_ol,
        "tip_acceleration_rms_in_band_m_s2": band_cl,
        "rms_reduction_in_band_db": float(20 * np.log10(band_ol / band_cl)),
        "settling_time_open_loop_s": _settling_time(t, az_ol),
        "settling_time_s": _settling_time(t, az_cl),
        "max_cylinder_force_n": force.tolist(),
        "cylinder_force_limit_n": [j.cylinder.max_force_n for j in joints],
        "max_cylinder_flow_m3_s": flow.tolist(),
        "valve_flow_limit_m3_s": loop.limits.valve_flow_m3_s,
        "max_correction_m": float(np.abs(closed.signals["control_correction"]).max()),
        "correction_limit_m": loop.limits.max_correction_m,
        "saturated_samples": int(loop.saturated_samples),
        "controller_samples": int(loop.samples),
    } | report_fatigue
    return {"report": report, "open_loop": open_loop, "closed_loop": closed, "decay_open_loop": decay_ol,
            "decay_closed_loop": decay_cl}


def plot(result: dict, path=None, ax=None):
    """Tip acceleration against time and its spectrum (open and closed loop, the stroke harmonics n·f marked, the
    natural frequencies labelled above the panel), and the free decays; returns the Figure (``ax``: three Axes to
    draw into; ``path``: also write it)."""
    from boompump.figures import finish, panels

    rep = result["report"]
    fig, ax = panels(ax, 3, 3, 1, (9, 9.5))
    name = rep["controller"] + (" + harmonic cancellation" if rep.get("harmonic_cancellation") else "")
    for key, label, color in (("open_loop", "open loop", "0.5"), ("closed_loop", name, "C0")):
        r = result[key]
        a = r.signals["tip5_acceleration"][:, 1]
        ax[0].plot(r.time_s, a, color=color, lw=0.8, label=label)
        keep = r.time_s >= 0.5 * r.time_s[-1]
        x = a[keep] - a[keep].mean()
        spec = np.abs(np.fft.rfft(x * np.hanning(len(x)))) * 2 / (0.5 * len(x))
        fr = np.fft.rfftfreq(len(x), r.time_s[1] - r.time_s[0])
        ax[1].semilogy(fr, spec + 1e-9, color=color, lw=0.9, label=label)
    for key, label, color in (("decay_open_loop", "open loop", "0.5"), ("decay_closed_loop", name, "C0")):
        r = result[key]
        ax[2].plot(r.time_s, r.signals["tip5_acceleration"][:, 1], color=color, lw=0.8, label=label)
    f_max = 6.0
    f_stroke = rep["pump_frequency_hz"]
    for n in range(1, int(f_max / f_stroke) + 1):  # the stroke harmonics: the point of the spectrum
        ax[1].axvline(n * f_stroke, color="C2", lw=0.6, alpha=0.5, label="stroke harmonics n·f" if n == 1 else None)
    top = ax[1].secondary_xaxis("top")  # natural frequencies as ticks above the panel, off the peaks
    fns = [f for f in rep["natural_frequencies_hz"] if f < f_max]
    top.set_xticks(fns, [f"f{k + 1}" for k in range(len(fns))], color="C3", fontsize=8)
    for fn in fns:
        ax[1].axvline(fn, color="C3", ls=":", lw=0.8)
    ax[0].set(xlabel="time [s]", ylabel="tip-5 vertical acceleration [m/s²]",
              title=f"{rep['config']}, pumping at {f_stroke:.3f} Hz: {rep['rms_reduction_db']:.1f} dB")
    ax[1].set(xlabel="frequency [Hz]", ylabel="amplitude [m/s²]", xlim=(0, f_max),
              title="steady-state spectrum (natural frequencies above)")
    ax[2].set(xlabel="time [s]", ylabel="tip-5 vertical acceleration [m/s²]",
              title=f"free decay from a {TIP_LOAD_N / 1e3:g} kN tip load: "
                    f"ζ1 {rep['first_mode_damping_ratio_open_loop']:.3f} → {rep['first_mode_damping_ratio']:.3f}")
    for a in ax:
        a.legend(loc="upper right", fontsize=8)
        a.grid(alpha=0.3)
    fig.tight_layout()
    finish(fig, path)
    return fig
