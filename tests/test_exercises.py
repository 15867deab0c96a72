"""The graders pass the reference solution and catch the usual mistakes."""
import numpy as np
import pytest

from workbook.camera import depth_to_points
from workbook.exercises import ExerciseFailed, grade_depth_to_points


def test_grader_passes_the_reference(capsys):
    assert grade_depth_to_points(depth_to_points) is True
    assert "all checks passed" in capsys.readouterr().out


def _valid(depth):
    v, u = np.nonzero(np.isfinite(depth))
    return u, v, depth[v, u]


def swapped(depth, K):
    u, v, z = _valid(depth)
    return np.column_stack([(v - K[0, 2]) * z / K[0, 0], (u - K[1, 2]) * z / K[1, 1], z])


def no_principal_point(depth, K):
    u, v, z = _valid(depth)
    return np.column_stack([u * z / K[0, 0], v * z / K[1, 1], z])


def not_scaled_by_depth(depth, K):
    u, v, z = _valid(depth)
    return np.column_stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], z])


def focal_lengths_swapped(depth, K):
    u, v, z = _valid(depth)
    return np.column_stack([(u - K[0, 2]) * z / K[1, 1], (v - K[1, 2]) * z / K[0, 0], z])


def keeps_nan_pixels(depth, K):
    v, u = np.indices(depth.shape).reshape(2, -1)
    z = depth.reshape(-1)
    return np.column_stack([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[1, 1], z])


def column_major(depth, K):
    u, v = np.nonzero(np.isfinite(depth).T)
    z = depth[v, u]
    return np.column_stack([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[1, 1], z])


def image_centre(depth, K):
    u, v, z = _valid(depth)
    h, w = depth.shape
    return np.column_stack([(u - (w - 1) / 2) * z / K[0, 0], (v - (h - 1) / 2) * z / K[1, 1], z])


def flipped_y(depth, K):
    return depth_to_points(depth, K) * [1, -1, 1]


def transposed_output(depth, K):
    return depth_to_points(depth, K).T


@pytest.mark.parametrize("wrong, hint", [
    (swapped, "x and y are swapped"),
    (no_principal_point, "principal point is missing"),
    (not_scaled_by_depth, "scaled by the depth"),
    (focal_lengths_swapped, "fx and fy are swapped"),
    (keeps_nan_pixels, "drop NaN"),
    (column_major, "wrong order"),
    (flipped_y, "do not flip its sign"),
    (transposed_output, "expected an (N, 3) array"),
    (lambda d, K: depth_to_points(d, K)[:, [1, 0, 2]], "columns are in the wrong order"),
    (image_centre, "not the centre of the image"),
    (lambda d, K: None, "returned None"),
    (lambda d, K: depth_to_points(d, K) + 0.001, "expected"),
])
def test_grader_names_the_mistake(wrong, hint):
    with pytest.raises(ExerciseFailed) as exc:
        grade_depth_to_points(wrong)
    assert hint in str(exc.value)


def test_unfinished_stub_raises_not_implemented():
    def stub(depth, K):
        raise NotImplementedError("write depth -> points here")
    with pytest.raises(NotImplementedError):
        grade_depth_to_points(stub)


# --- the RANSAC plane exercise ------------------------------------------------------------

from workbook.exercises import grade_plane_fit  # noqa: E402
from workbook.segmentation import fit_plane_ransac, plane_from_points, point_plane_distance  # noqa: E402


def reference_plane(points, distance, iterations, seed):
    return fit_plane_ransac(points, distance, iterations, seed)


def last_sample_not_best(points, distance, iterations, seed):
    rng = np.random.default_rng(seed)
    for _ in range(iterations):
        model = plane_from_points(points[rng.choice(len(points), 3, replace=False)])
    return model, point_plane_distance(points, model) < distance


def unnormalised(points, distance, iterations, seed):
    model, inliers = fit_plane_ransac(points, distance, iterations, seed)
    return model * 3, inliers


def inverted_mask(points, distance, iterations, seed):
    model, inliers = fit_plane_ransac(points, distance, iterations, seed)
    return model, ~inliers


def index_list(points, distance, iterations, seed):
    model, inliers = fit_plane_ransac(points, distance, iterations, seed)
    return model, np.flatnonzero(inliers)


def wrong_offset(points, distance, iterations, seed):
    model, _ = fit_plane_ransac(points, distance, iterations, seed)
    model = model.copy()
    model[3] += 0.05
    return model, point_plane_distance(points, model) < distance


def test_plane_grader_passes_the_reference(capsys):
    assert grade_plane_fit(reference_plane) is True
    assert "all checks passed" in capsys.readouterr().out


@pytest.mark.parametrize("wrong, hint", [
    (last_sample_not_best, "MOST inliers"),
    (unnormalised, "normalise the plane"),
    (inverted_mask, "inverted"),
    (index_list, "boolean mask"),
    (wrong_offset, "offset"),
    (lambda p, d, i, s: fit_plane_ransac(p, d, i, s)[0], "return a pair"),
])
def test_plane_grader_names_the_mistake(wrong, hint):
    with pytest.raises(ExerciseFailed) as exc:
        grade_plane_fit(wrong)
    assert hint in str(exc.value)


# --- the normal histogram exercise ------------------------------------------------------

from workbook.exercises import grade_normal_histogram  # noqa: E402
from workbook.features import normal_histogram  # noqa: E402


def _hist(normals, bins, rng=(-1, 1)):
    return np.concatenate([np.histogram(normals[:, i], bins=bins, range=rng)[0] for i in range(3)]).astype(float)


@pytest.mark.parametrize("right", [normal_histogram, lambda n, b: _hist(n, b) / len(n)])
def test_normal_grader_passes_right_answers(right):
    assert grade_normal_histogram(right) is True


@pytest.mark.parametrize("wrong, hint", [
    (lambda n, b: _hist(n, b), "divide each component"),
    (lambda n, b: _hist(n, b) / _hist(n, b).sum(), "on its own"),
    (lambda n, b: _hist(n, b) / _hist(n, b).reshape(3, b).max(axis=1).repeat(b), "not by the largest"),
    (lambda n, b: _hist(n, b, (0, 1)) / len(n), "range=(-1, 1)"),
    (lambda n, b: np.histogram(n.ravel(), bins=b, range=(-1, 1))[0] / n.size, "one histogram per component"),
    (lambda n, b: None, "returned None"),
])
def test_normal_grader_names_the_mistake(wrong, hint):
    with pytest.raises(ExerciseFailed) as exc:
        grade_normal_histogram(wrong)
    assert hint in str(exc.value)
