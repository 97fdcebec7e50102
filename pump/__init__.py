"""The concrete pump (paper section IV): oil side, pistons, S-valve changeover, concrete side and pipeline forces.

Public API: `load_pump`, `PumpParameters`, `Pump`, `oil_flow_for_stroke_frequency`,
`stroke_frequency_for_oil_flow`, `pipeline_forces`, `PipelineForces`, `head_from_path`.
"""

from boompump.pump.config import PumpParameters, load_pump
from boompump.pump.model import Pump
from boompump.pump.oil_side import (
    max_oil_flow_m3_s,
    max_stroke_frequency_hz,
    oil_flow_for_stroke_frequency,
    stroke_frequency_for_oil_flow,
)
from boompump.pump.pipeline import PipelineForces, head_from_path, pipeline_forces

__all__ = [
    "PumpParameters", "load_pump", "Pump", "oil_flow_for_stroke_frequency", "stroke_frequency_for_oil_flow",
    "max_oil_flow_m3_s", "max_stroke_frequency_hz", "PipelineForces", "pipeline_forces", "head_from_path",
]
