"""Pictures of the buffers: the rollout length L per frame and slot, both directions."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from repho.recovery.buffers import DirectionBuffers, direction_name  # noqa: E402


def length_heatmap(buffers: list[DirectionBuffers], epoch: int) -> Figure:
    """One panel per direction: L of slots 1-3 (rows) over frames (columns), shared colour scale.

    Slot 3 is the inter-direction slot. A bright band means long rollouts start there.
    """
    vmax = max(1, max(int(b.self_.length.max()) for b in buffers))
    fig, axes = plt.subplots(len(buffers), 1, figsize=(10, 1.6 + 1.2 * len(buffers)), squeeze=False)
    for ax, b in zip(axes[:, 0], buffers):
        im = ax.imshow(b.self_.length.T, aspect="auto", interpolation="nearest", cmap="viridis",
                       vmin=0, vmax=vmax, origin="lower")
        ax.set_yticks(np.arange(3), ["slot 1", "slot 2", "slot 3"])
        ax.set_ylabel(direction_name(b.direction))
        fig.colorbar(im, ax=ax, label="L (frames)")
    axes[-1, 0].set_xlabel("frame")
    axes[0, 0].set_title(f"stored rollout length L per frame and slot, epoch {epoch}")
    fig.tight_layout()
    return fig


def close_figure(fig: Figure) -> None:
    """Free a figure made by this module."""
    plt.close(fig)
