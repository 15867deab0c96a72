"""The colours the workbook draws clusters in, shared by the matplotlib
figures (`workbook.view`) and the meshcat viewer (`workbook.view`)."""
from __future__ import annotations

import numpy as np

# Distinct colours for clusters (matplotlib's tab10, then tab20's light half).
CLUSTER_COLOURS = np.array([
    [0.12, 0.47, 0.71], [1.00, 0.50, 0.05], [0.17, 0.63, 0.17], [0.84, 0.15, 0.16],
    [0.58, 0.40, 0.74], [0.55, 0.34, 0.29], [0.89, 0.47, 0.76], [0.50, 0.50, 0.50],
    [0.74, 0.74, 0.13], [0.09, 0.75, 0.81], [0.68, 0.78, 0.91], [1.00, 0.73, 0.47],
    [0.60, 0.87, 0.54], [1.00, 0.60, 0.59], [0.77, 0.69, 0.84], [0.77, 0.61, 0.58],
])


def cluster_colour(i: int) -> np.ndarray:
    """The RGB (3,) in [0, 1] of cluster `i`; the colours repeat after len(CLUSTER_COLOURS)."""
    return CLUSTER_COLOURS[i % len(CLUSTER_COLOURS)]
