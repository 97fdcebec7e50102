"""The interfaces people expect: python-control models that keep their signal names, plots that return their
Figure and draw into a given Axes."""

from __future__ import annotations

import numpy as np

import boompump


def test_reduced_model_keeps_its_signal_names_and_dynamics():
    import control

    full = boompump.linearize("long-span")
    red = boompump.linearize("long-span", n_modes=4)
    assert red.input_labels == full.input_labels and red.output_labels == full.output_labels
    assert red.state_labels[:8] == [f"mode{k}_{p}" for k in range(1, 5) for p in ("re", "im")]
    assert red.state_labels[8:] == [f"valve{j}" for j in range(5)]
    # the reduction keeps the first modes and the static gain (residualised)
    f_full = np.sort(np.abs(np.linalg.eigvals(full.A)))
    f_red = np.sort(np.abs(np.linalg.eigvals(red.A)))
    osc = lambda A: np.sort(np.abs(np.linalg.eigvals(A)[np.linalg.eigvals(A).imag > 1e-6]))  # noqa: E731
    np.testing.assert_allclose(osc(red.A)[:4], osc(full.A)[:4], rtol=1e-9)
    static = [i for i, n in enumerate(full.output_labels) if not n.endswith("_m_s2")]  # accelerations: 0 at DC
    np.testing.assert_allclose(control.dcgain(red[:, :5])[static], control.dcgain(full[:, :5])[static], rtol=1e-6,
                               atol=1e-9)
    sampled = boompump.linearize("long-span", n_modes=4, dt_s=0.01)
    assert sampled.input_labels == full.input_labels and sampled.dt == 0.01
    assert f_full.size > f_red.size


def test_plots_return_their_figure_and_draw_into_given_axes(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from boompump.boom.modal import modes
    from boompump.boom.physics import BoomPhysics
    from boompump.pump.config import load_pump
    from boompump.pump.standalone import sensitivity
    from boompump.render.plots import plot_modes, plot_pump_sensitivity

    physics = BoomPhysics(boompump.load_boom(), "long-span")
    fig = plot_modes(physics, modes(physics, 2), tmp_path / "m.png", count=2)
    assert isinstance(fig, matplotlib.figure.Figure) and (tmp_path / "m.png").stat().st_size > 1000
    own, axes = plt.subplots(1, 2)
    assert plot_modes(physics, modes(physics, 2), count=2, ax=axes) is own
    assert all(a.lines for a in axes) and not list(tmp_path.glob("*.part"))
    result = sensitivity(load_pump(), (0.5, 1.0), (0.0, 20.0), min_duration_s=4.0, strokes=2)
    own, axes = plt.subplots(2, 2)
    assert plot_pump_sensitivity(result, ax=axes) is own and all(a.lines for a in axes.flat)
    try:
        plot_pump_sensitivity(result, ax=axes.flat[0])
    except ValueError as exc:
        assert "4 panels" in str(exc)
    else:
        raise AssertionError("one Axes for four panels was accepted")
    plt.close("all")


def test_cosimulation_plots_return_figures_and_mark_the_stroke_harmonics(tmp_path):
    import matplotlib.pyplot as plt

    from boompump.cosim import plots
    from boompump.cosim.results import plot_results

    res = boompump.simulate("long-span", pump_frequency_hz=0.4, duration_s=25.0)
    paths = plot_results(res, tmp_path)
    assert [p.name for p in paths] == ["tip_acceleration.png", "tip_acceleration_spectrum.png", "pump.png",
                                       "envelope.png", "section_stress.png", "section_life.png"]  # (issue 15's two)
    assert all(p.stat().st_size > 1000 for p in paths)
    own, ax = plt.subplots()
    assert plots.plot_spectrum(res, ax=ax) is own
    harmonics = [ln for ln in ax.lines if ln.get_xdata()[0] == ln.get_xdata()[-1] and ln.get_color() == "C3"]
    assert len(harmonics) == int(plots.SPECTRUM_MAX_HZ / 0.4)  # n·f up to the panel's end
    own, axes = plt.subplots(2, 1)
    plots.plot_envelope(res, ax=axes)
    assert len(axes[0].lines) == 4 and axes[0].get_title().startswith("boom pose, motion about the mean magnified")
    plt.close("all")
