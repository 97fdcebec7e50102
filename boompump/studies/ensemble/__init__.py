"""Uncertainty as an output: an ensemble of co-simulations around a scenario, over the registry of uncertain
parameters (``models/uncertainty.toml``, docs/uncertainty.md).

* `registry`: the uncertain parameters as data (nominal, range, distribution, source, the file keys they override),
  validated once at load;
* `members`: quasi-random, seeded parameter values (scrambled Sobol'), each member's boom and pump, one member's run;
* `run`: plan (validate, run nothing), run on a process pool, reduce to 5/50/95 % bands and Spearman ranks;
* `plots`: ensemble.png.

`write_ensemble` writes ensemble.json (atomically) and ensemble.png beside the nominal run's files::

    plan = plan_ensemble(scenario, 32, seed=0)
    ens = run_ensemble(plan, nominal_results, workers=2)
    write_ensemble(ens, "out")
"""

from __future__ import annotations

import json
from pathlib import Path

from boompump.io import atomic_write_text

from .members import OUTPUTS, member_inputs, sample
from .registry import Parameter, Registry, load_registry, parse_registry
from .run import Ensemble, Plan, check_members, check_seed, check_workers, plan_ensemble, run_ensemble, summary_of, to_json

__all__ = ["OUTPUTS", "Ensemble", "Parameter", "Plan", "Registry", "check_members", "check_seed", "check_workers",
           "load_registry",
           "member_inputs", "parse_registry", "plan_ensemble", "run_ensemble", "sample", "summary_of", "to_json",
           "write_ensemble"]


def write_ensemble(ens: Ensemble, out_dir) -> dict:
    """Write ensemble.json (`to_json`, atomically) and ensemble.png into ``out_dir``; returns `summary_of`."""
    import matplotlib.pyplot as plt

    from .plots import plot_ensemble

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    data = to_json(ens)
    data["files"] = ["ensemble.json", "ensemble.png"]
    plt.close(plot_ensemble(data, out / "ensemble.png"))
    atomic_write_text(out / "ensemble.json", json.dumps(data, indent=2, allow_nan=False) + "\n")
    return summary_of(ens)
