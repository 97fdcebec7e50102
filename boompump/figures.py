"""The figure conventions every plot of the package follows (a foundation module: matplotlib only).

A plot function returns its matplotlib Figure and draws into the Axes it is given (``ax``: one Axes, or a sequence
of as many as the plot has panels, `panels`), or into a new figure; with a ``path`` it also writes the figure,
atomically (`finish`). One unit notation everywhere: "quantity [unit]", with ², ³ and SI prefixes.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from boompump.io import atomic_save_figure  # noqa: E402


def panels(ax, n: int, rows: int, cols: int, figsize, **kwargs):
    """The figure and ``n`` Axes to draw into: those of ``ax`` (one Axes or a sequence of at least ``n``), or a new
    ``rows`` x ``cols`` figure."""
    if ax is None:
        fig, axes = plt.subplots(rows, cols, figsize=figsize, squeeze=False, **kwargs)
        axes = list(axes.flat)
        for extra in axes[n:]:
            extra.set_visible(False)
        return fig, axes[:n]
    axes = list(np.atleast_1d(ax).flat)
    if len(axes) < n:
        raise ValueError(f"ax: this plot has {n} panels, got {len(axes)} Axes")
    return axes[0].figure, axes[:n]


def finish(fig, path) -> None:
    """Write the figure to ``path`` if given (atomically)."""
    if path is not None:
        atomic_save_figure(fig, path)
