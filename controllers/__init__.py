"""Active vibration controllers acting through the boom's cylinders (built by a later issue)."""
