"""Boom files built in tests: a uniform cantilever and variations of the default boom."""

from __future__ import annotations

import tomllib

from boompump import models
from boompump.boom.boomfile import parse_boom

CANTILEVER_TOML = """
name = "cantilever"
base_height_m = 0.0
[pipeline]
inner_diameter_m = 0.125
steel_mass_per_length_kg_m = 0.0
concrete_density_kg_m3 = 2400.0
filled = false
[[links]]
name = "beam"
length_m = {length}
EI_Nm2 = {EI}
mass_per_length_kg_m = {mu}
{elements_line}
[[joints]]
name = "root"
clamped = true
[configurations]
straight = [0.0]
"""


def cantilever(length=10.0, EI=2.0e9, mu=100.0, elements=None):
    """A uniform clamped-free beam; `elements=None` leaves the key out (the file default)."""
    line = "" if elements is None else f"elements = {elements}"
    text = CANTILEVER_TOML.format(length=length, EI=EI, mu=mu, elements_line=line)
    return parse_boom(tomllib.loads(text), source=text)


def boom40_data() -> dict:
    return tomllib.loads(models.path("boom40.toml").read_text())


def boom40_with(elements=None, damping=True, **top):
    data = boom40_data()
    if elements is not None:
        for link in data["links"]:
            link["elements"] = elements
    if not damping:
        data["damping"]["alpha_per_s"] = 0.0
        data["damping"]["beta_s"] = 0.0
        for j in data["joints"]:
            j["damper_Nms_per_rad"] = 0.0
    data.update(top)
    return parse_boom(data)
