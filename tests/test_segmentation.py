"""The loop RANSAC that notebook 03 times against the vectorised one."""
import tracemalloc

import numpy as np

from workbook.perception import fit_plane_ransac


def test_loop_ransac_refits_without_an_n_by_n_matrix():
    """The final least-squares refit takes the plane's normal from a thin SVD:
    with 20 000 inliers a full SVD's U alone would be 20 000 x 20 000 doubles
    (3.2 GB). Measured by allocation, not by time: the whole fit stays under
    50 MB, and it still finds the plane."""
    rng = np.random.default_rng(0)
    xy = rng.uniform(-0.5, 0.5, (20_000, 2))
    points = np.column_stack([xy, 0.61 + rng.normal(0, 0.001, len(xy))])
    tracemalloc.start()
    try:
        model, inliers = fit_plane_ransac(points, 0.006, iterations=20, seed=0)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 50e6, f"peak {peak / 1e6:.0f} MB"
    assert inliers.mean() > 0.99 and abs(-model[3] / model[2] - 0.61) < 0.001
