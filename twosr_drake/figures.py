"""Saving report figures: a PNG to look at and an SVG beside it to print or zoom into.

Every figure of ``twosr simulate``, ``twosr plan`` and ``twosr thermal`` goes through
``save_figure``, so they share one resolution, keep their labels inside the canvas, and are
closed once written (an open pyplot figure is never freed, so repeated runs would grow).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (the backend must be chosen first)

PNG_DPI = 110
"""Raster resolution (dots per inch): a 9-inch-wide page is about 1000 px wide."""

VECTOR_FORMAT = "svg"
"""Vector copy written beside each PNG (any format matplotlib writes: svg, pdf)."""


def save_figure(fig, png_path: str | Path) -> list[Path]:
    """Write ``fig`` as png_path and a vector copy with the same stem, then close it.

    The bounding box is fitted to the drawn content, so no label or legend is clipped.

    Returns:
        [png path, vector path].
    """
    png_path = Path(png_path)
    vector_path = png_path.with_suffix(f".{VECTOR_FORMAT}")
    try:
        fig.savefig(png_path, dpi=PNG_DPI, bbox_inches="tight")
        # The vector copy keeps text as text (searchable, and small).
        with matplotlib.rc_context({"svg.fonttype": "none"}):
            fig.savefig(vector_path, bbox_inches="tight")
    finally:
        plt.close(fig)
    return [png_path, vector_path]
