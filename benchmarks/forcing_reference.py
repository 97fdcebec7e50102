"""The forcing models side by side (issue 14, item 5): the paper's rigid column against the compressible line, with
and without the end hose, in long-span pumping at 0.40 and 0.45 Hz; a markdown table of the headline numbers and a
figure of the 0.40 Hz tip spectra.

    python benchmarks/forcing_reference.py [--duration 60] [--plot docs/forcing_spectra.png]
    OLD_PYTHON benchmarks/forcing_reference.py --before     (an earlier revision: its default model only)

Variants: "rigid" (pump file line.model = "rigid": eqs. 10-11, the column an added mass, eta a uniform slip),
"line" (line.model = "compressible": boompump.pump.line fed by the compressible charge), each on boom40 as shipped
and on boom40 with its default [hose] table (the hose chain replaces the 150 kg point mass, the tip bend's thrust
and the hose's pipe forces act on the boom). Each run starts from the trimmed equilibrium, ramps the pump up over
5 s and is analysed over its second half (`boompump.cosim.results.summary`).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from boompump.cosim.results import summary
from boompump.cosim.scenario import load_scenario
from boompump.cosim.simulation import CoSimulation

HEADLINES = [
    ("tip RMS [m/s²]", lambda s: s["tip_acceleration_rms_m_s2"], "{:.3f}"),
    ("tip peak [m/s²]", lambda s: s["tip_acceleration_peak_m_s2"], "{:.2f}"),
    ("dominant [Hz]", lambda s: s["dominant_frequency_hz"], "{:.3f}"),
    ("tip 3 RMS [m/s²]", lambda s: s["tip3_acceleration_rms_m_s2"], "{:.3f}"),
    ("max inlet p [bar]", lambda s: s["max_inlet_pressure_pa"] / 1e5, "{:.1f}"),
    ("max F cyl 1 [kN]", lambda s: s["max_cylinder_force_per_cylinder_n"][0] / 1e3, "{:.0f}"),
    ("max F cyl 4 [kN]", lambda s: s["max_cylinder_force_per_cylinder_n"][3] / 1e3, "{:.0f}"),
    ("f1 / f2 / f3 [Hz]", lambda s: " / ".join(f"{f:.3f}" for f in s["natural_frequencies_hz"][:3]), "{}"),
]


def _files(tmp: Path) -> dict[str, tuple[str | None, str | None]]:
    from boompump import models

    rigid = tmp / "rigid.toml"
    rigid.write_text('[line]\nmodel = "rigid"\n', encoding="utf-8")
    line = tmp / "line.toml"
    line.write_text('[line]\nmodel = "compressible"\n', encoding="utf-8")
    hose = tmp / "boom40_hose.toml"
    hose.write_text(models.path("boom40.toml").read_text(encoding="utf-8") + "\n[hose]\n", encoding="utf-8")
    return {"rigid": (str(rigid), None), "line": (str(line), None), "rigid + hose": (str(rigid), str(hose)),
            "line + hose": (str(line), str(hose))}


def run(variant_files: dict, frequency_hz: float, duration_s: float) -> dict:
    base = load_scenario("pumping")
    base = dataclasses.replace(base, duration_s=duration_s,
                               pump=dataclasses.replace(base.pump, stroke_frequency_hz=frequency_hz))
    out = {}
    for name, (pump_file, boom_file) in variant_files.items():
        sc = dataclasses.replace(base, pump_file=pump_file, boom=boom_file)
        t0 = time.perf_counter()
        res = CoSimulation(sc).run(progress=False)
        out[name] = (summary(res), res, time.perf_counter() - t0)
        print(f"  {name} at {frequency_hz:g} Hz: {res.status}, {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return out


def spectrum(res, t_from: float):
    w = res.time_s >= t_from
    a = res.signals["tip5_acceleration"][w, -1]
    a = a - a.mean()
    dt = res.time_s[1] - res.time_s[0]
    amp = 2.0 * np.abs(np.fft.rfft(a * np.hanning(len(a)))) / np.hanning(len(a)).sum()
    return np.fft.rfftfreq(len(a), dt), amp


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--before", action="store_true", help="an earlier revision: its default model only")
    ap.add_argument("--plot", default=None, help="write the 0.40 Hz spectra figure here")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        files = {"before (default)": (None, None)} if args.before else _files(Path(tmp))
        results = {f: run(files, f, args.duration) for f in (0.40, 0.45)}
    names = list(files)
    print(f"# {' '.join(sys.argv)}; long-span, {args.duration:g} s, analysed over the second half; "
          f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    for f, rows in results.items():
        print(f"\n**{f:.2f} Hz**\n")
        print("| | " + " | ".join(names) + " |")
        print("|---|" + "---|" * len(names))
        for label, get, fmt in HEADLINES:
            print(f"| {label} | " + " | ".join(fmt.format(get(rows[n][0])) for n in names) + " |")
        print("| real time | " + " | ".join(f"{rows[n][0]['real_time_factor']:.0f}x" for n in names) + " |")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        from boompump.figures import finish, panels

        fig, (ax,) = panels(None, 1, 1, 1, (10, 4.5))
        for i, n in enumerate(names):
            s, res, _ = results[0.40][n]
            fr, amp = spectrum(res, args.duration / 2)
            ax.semilogy(fr, amp + 1e-9, lw=0.9, color=f"C{i}", label=f"{n}: RMS {s['tip_acceleration_rms_m_s2']:.2f} m/s²")
        for k in range(1, 13):
            ax.axvline(0.40 * k, color="0.8", lw=0.5, zorder=0)
        ax.set_xlim(0, 6)
        ax.set_ylim(1e-4, 10)
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel("vertical tip acceleration amplitude [m/s²]")
        ax.set_title("long-span, pumping at 0.40 Hz: link-5 tip spectrum by forcing model (grey: n x 0.40 Hz)",
                     fontsize=10)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
        finish(fig, args.plot)
        print(f"\nfigure: {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
