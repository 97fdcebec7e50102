"""Changeover (paper section IV, Fig. 5): proximity sensors, direction valve and S-valve swing.

Sequence, per stroke (delivering piston c, the other one refilling):
1. DELIVERING: the direction valve feeds the main pump flow into the piston side of c and drains the other
   piston side to tank; the S-valve connects cylinder c to the pipeline.
2. The proximity sensor of c trips at y_c >= stroke - sensor_offset (event-located: the step is cut to end at
   the crossing): the stroke is counted, the direction valve closes the supply (at once, or over
   valve_closing_time_s) and goes to neutral (pump unloaded, drive ports blocked), the S-valve starts to swing.
3. SWINGING for swing_time_s: neither cylinder delivers. The piston c brakes (oil decompression, the refilling
   piston running into its cap-end cushion and stopping the slave circuit: the interlock); the column, braked
   only by line friction and head, separates from the piston (the gap is tracked) and coasts, then flows back
   under the head and closes the gap again. The inlet pressure falls to the separation pressure / static head:
   the pulse that excites the boom.
4. At the end of the swing the S-valve joins the column to the other cylinder's concrete (the void of the gap
   stays in the old cylinder, which refills from the hopper): if the column runs back onto the new piston, a
   plastic impact; the direction valve feeds the new piston and the column is accelerated again (relief-limited
   at first): the inlet pressure recovers.

`s_valve_state()` of the pump returns one of the constants below.
"""

from __future__ import annotations

#: S-valve connects cylinder 1 (piston 1 delivering).
CYLINDER_1 = 0
#: S-valve connects cylinder 2 (piston 2 delivering).
CYLINDER_2 = 1
#: S-valve swinging (neither cylinder delivers).
SWINGING = 2

STATE_NAMES = {CYLINDER_1: "cylinder 1", CYLINDER_2: "cylinder 2", SWINGING: "swinging"}


def sensor_tripped(y_m: float, stroke_m: float, sensor_offset_m: float) -> bool:
    """True when the delivering piston has reached its end-of-stroke proximity sensor."""
    return y_m >= stroke_m - sensor_offset_m
