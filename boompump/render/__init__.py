"""Output people look at (floor 6): offscreen clips of a co-simulation (`clips`) and plots (`plots`)."""
