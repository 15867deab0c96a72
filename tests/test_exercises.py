"""Every exercise's grader passes right answers, refuses the package's own
function, and names the mistake of at least six realistic wrong answers,
each with its own hint."""
import collections
from pathlib import Path

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist
from scipy.spatial.transform import Rotation

from workbook import exercises
from workbook.sim import depth_to_points, tilt_degrees
from workbook.learning import fit_novelty, nearest_reference
from workbook.perception import (euclidean_clusters, normal_histogram, fit_plane_ransac, plane_from_points,
    point_plane_distance)
from workbook.exercises import EXERCISES, solutions
from workbook.exercises import ExerciseFailed
from workbook.exercises._colour_grid import colour_grid
from workbook.exercises._pose import sdf_transform
from workbook.learning import occupancy_colour_grid
from workbook.manipulation import object_box

# Each exercise: (grader, [(wrong answer, mistake, part of the hint), ...]), filled in below.
WRONG = collections.defaultdict(list)


def wrong(exercise, mistake, hint):
    def register(fn):
        WRONG[exercise].append((fn, mistake, hint))
        return fn
    return register


def grader(exercise):
    return getattr(exercises, next(e.grader for e in EXERCISES if e.function == exercise))


# --- 01 back-projection ------------------------------------------------------------------------

def _valid(depth):
    v, u = np.nonzero(np.isfinite(depth))
    return u, v, depth[v, u]


@wrong("my_depth_to_points", "swapped_xy", "x and y are swapped")
def swapped(depth, K):
    u, v, z = _valid(depth)
    return np.column_stack([(v - K[0, 2]) * z / K[0, 0], (u - K[1, 2]) * z / K[1, 1], z])


@wrong("my_depth_to_points", "no_principal_point", "principal point is missing")
def no_principal_point(depth, K):
    u, v, z = _valid(depth)
    return np.column_stack([u * z / K[0, 0], v * z / K[1, 1], z])


@wrong("my_depth_to_points", "not_scaled_by_depth", "scaled by the depth")
def not_scaled_by_depth(depth, K):
    u, v, z = _valid(depth)
    return np.column_stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], z])


@wrong("my_depth_to_points", "focal_lengths_swapped", "fx and fy are swapped")
def focal_lengths_swapped(depth, K):
    u, v, z = _valid(depth)
    return np.column_stack([(u - K[0, 2]) * z / K[1, 1], (v - K[1, 2]) * z / K[0, 0], z])


@wrong("my_depth_to_points", "fx_for_y", "y uses fx")
def fx_for_y(depth, K):
    u, v, z = _valid(depth)
    return np.column_stack([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[0, 0], z])


@wrong("my_depth_to_points", "multiplies_by_focal_length", "divides by the focal length")
def multiplies_by_focal_length(depth, K):
    u, v, z = _valid(depth)
    return np.column_stack([(u - K[0, 2]) * K[0, 0] / z, (v - K[1, 2]) * K[1, 1] / z, z])


@wrong("my_depth_to_points", "keeps_nan_pixels", "drop NaN")
def keeps_nan_pixels(depth, K):
    v, u = np.indices(depth.shape).reshape(2, -1)
    z = depth.reshape(-1)
    return np.column_stack([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[1, 1], z])


@wrong("my_depth_to_points", "wrong_order", "wrong order: go through the pixels row by row")
def column_major(depth, K):
    u, v = np.nonzero(np.isfinite(depth).T)
    z = depth[v, u]
    return np.column_stack([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[1, 1], z])


@wrong("my_depth_to_points", "image_centre", "not the centre of the image")
def image_centre_minus_one(depth, K):
    u, v, z = _valid(depth)
    h, w = depth.shape
    return np.column_stack([(u - (w - 1) / 2) * z / K[0, 0], (v - (h - 1) / 2) * z / K[1, 1], z])


@wrong("my_depth_to_points", "image_centre", "not the centre of the image")
def image_centre_half(depth, K):
    u, v, z = _valid(depth)
    h, w = depth.shape
    return np.column_stack([(u - w / 2) * z / K[0, 0], (v - h / 2) * z / K[1, 1], z])


@wrong("my_depth_to_points", "one_based_pixels", "start at 0")
def one_based_pixels(depth, K):
    u, v, z = _valid(depth)
    u, v = u + 1, v + 1
    return np.column_stack([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[1, 1], z])


@wrong("my_depth_to_points", "millimetres", "1000 times too large")
def millimetres(depth, K):
    return depth_to_points(depth, K) * 1000


@wrong("my_depth_to_points", "depth_as_ray_length", "not the length of the ray")
def depth_as_ray_length(depth, K):
    u, v, z = _valid(depth)
    ray = np.column_stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(z)])
    return ray / np.linalg.norm(ray, axis=1, keepdims=True) * z[:, None]


@wrong("my_depth_to_points", "flipped_y", "do not flip its sign")
def flipped_y(depth, K):
    return depth_to_points(depth, K) * [1, -1, 1]


@wrong("my_depth_to_points", "wrong_shape", "expected an (N, 3) array")
def transposed_output(depth, K):
    return depth_to_points(depth, K).T


@wrong("my_depth_to_points", "columns_reordered", "columns are in the wrong order")
def yx_columns(depth, K):
    return depth_to_points(depth, K)[:, [1, 0, 2]]


@wrong("my_depth_to_points", "returned_none", "returned None")
def forgot_return(depth, K):
    depth_to_points(depth, K)


@wrong("my_depth_to_points", "other", "mm off")
def slightly_off(depth, K):
    return depth_to_points(depth, K) + 0.001


# --- 02 radius outlier filter --------------------------------------------------------------------

def _neighbours(points, radius):
    return cKDTree(points).query_ball_point(points, radius, return_length=True)


@wrong("my_radius_outlier", "counts_itself", "counts the point itself")
def counts_itself(points, radius, min_points):
    return _neighbours(points, radius) >= min_points


@wrong("my_radius_outlier", "strictly_more", "at least min_points (>=)")
def strictly_more(points, radius, min_points):
    return _neighbours(points, radius) - 1 > min_points


@wrong("my_radius_outlier", "inverted_mask", "inverted")
def inverted_outliers(points, radius, min_points):
    return _neighbours(points, radius) - 1 < min_points


@wrong("my_radius_outlier", "radius_as_diameter", "not its diameter")
def radius_as_diameter(points, radius, min_points):
    return _neighbours(points, radius / 2) - 1 >= min_points


@wrong("my_radius_outlier", "radius_doubled", "not twice it")
def radius_doubled(points, radius, min_points):
    return _neighbours(points, 2 * radius) - 1 >= min_points


@wrong("my_radius_outlier", "squared_radius", "squared distances with the radius")
def squared_distances(points, radius, min_points):
    d2 = ((points[:, None, :] - points[None, :, :]) ** 2).sum(axis=2)
    return (d2 <= radius).sum(axis=1) - 1 >= min_points


@wrong("my_radius_outlier", "returned_indices", "not the indices")
def kept_indices(points, radius, min_points):
    return np.flatnonzero(_neighbours(points, radius) - 1 >= min_points)


@wrong("my_radius_outlier", "returned_points", "not the kept points")
def kept_points(points, radius, min_points):
    return points[_neighbours(points, radius) - 1 >= min_points]


@wrong("my_radius_outlier", "other", "points differ")
def half_the_neighbours(points, radius, min_points):
    return _neighbours(points, radius) - 1 >= min_points // 2


# --- 03 RANSAC plane --------------------------------------------------------------------------------

def ransac(points, distance, iterations, seed, make_d=lambda n, p0: -n @ p0, threshold=None, pick_last=False):
    """A learner's RANSAC with one knob per mistake."""
    rng = np.random.default_rng(seed)
    best, best_count = None, -1
    threshold = distance if threshold is None else threshold
    for _ in range(iterations):
        p0, p1, p2 = points[rng.choice(len(points), 3, replace=False)]
        n = np.cross(p1 - p0, p2 - p0)
        n /= np.linalg.norm(n)
        model = np.append(n, make_d(n, p0))
        count = np.sum(np.abs(points @ n + model[3]) < threshold)
        if pick_last or count > best_count:
            best, best_count = model, count
    return best, np.abs(points @ best[:3] + best[3]) < threshold


@wrong("my_fit_plane", "not_the_best_sample", "MOST inliers")
def last_sample_not_best(points, distance, iterations, seed):
    return ransac(points, distance, iterations, seed, pick_last=True)


@wrong("my_fit_plane", "d_sign", "d has the wrong sign")
def d_wrong_sign(points, distance, iterations, seed):
    return ransac(points, distance, iterations, seed, make_d=lambda n, p0: n @ p0)


@wrong("my_fit_plane", "wrong_threshold", "use `distance` as given")
def distance_in_cm(points, distance, iterations, seed):
    return ransac(points, distance, iterations, seed, threshold=100 * distance)


@wrong("my_fit_plane", "least_squares_all", "least-squares plane through ALL the points")
def least_squares_all(points, distance, iterations, seed):
    centre = points.mean(axis=0)
    n = np.linalg.svd(points - centre)[2][-1]
    model = np.append(n, -n @ centre)
    return model, point_plane_distance(points, model) < distance


@wrong("my_fit_plane", "stale_inliers", "count them again from the refitted plane")
def refit_with_old_mask(points, distance, iterations, seed):
    model, inliers = ransac(points, distance, iterations, seed)
    centre = points[inliers].mean(axis=0)
    n = np.linalg.svd(points[inliers] - centre)[2][-1]
    return np.append(n, -n @ centre), inliers


@wrong("my_fit_plane", "unnormalised", "normalise the plane")
def unnormalised(points, distance, iterations, seed):
    model, inliers = fit_plane_ransac(points, distance, iterations, seed)
    return model * 3, inliers


@wrong("my_fit_plane", "inverted_mask", "inverted")
def inverted_mask(points, distance, iterations, seed):
    model, inliers = fit_plane_ransac(points, distance, iterations, seed)
    return model, ~inliers


@wrong("my_fit_plane", "not_a_mask", "boolean mask")
def index_list(points, distance, iterations, seed):
    model, inliers = fit_plane_ransac(points, distance, iterations, seed)
    return model, np.flatnonzero(inliers)


@wrong("my_fit_plane", "offset_plane", "offset")
def wrong_offset(points, distance, iterations, seed):
    model, _ = fit_plane_ransac(points, distance, iterations, seed)
    model = model.copy()
    model[3] += 0.05
    return model, point_plane_distance(points, model) < distance


@wrong("my_fit_plane", "bad_normal", "check how you make the normal")
def normal_from_one_edge(points, distance, iterations, seed):
    # The normal taken as the second edge itself, not a cross product: a plane across the table.
    rng = np.random.default_rng(seed)
    best, best_count = None, -1
    for _ in range(iterations):
        p0, p1, p2 = points[rng.choice(len(points), 3, replace=False)]
        n = (p2 - p0) / np.linalg.norm(p2 - p0)
        model = np.append(n, -n @ p0)
        count = np.sum(point_plane_distance(points, model) < distance)
        if count > best_count:
            best, best_count = model, count
    return best, point_plane_distance(points, best) < distance


@wrong("my_fit_plane", "mask_not_distance", "exactly the points within `distance` of your plane")
def mask_of_the_last_sample(points, distance, iterations, seed):
    # The best plane, but the mask left over from the loop's last sample.
    rng = np.random.default_rng(seed)
    best, best_count, inliers = None, -1, None
    for _ in range(iterations):
        model = plane_from_points(points[rng.choice(len(points), 3, replace=False)])
        inliers = point_plane_distance(points, model) < distance
        if inliers.sum() > best_count:
            best, best_count = model, inliers.sum()
    return best, inliers


@wrong("my_fit_plane", "not_a_pair", "return a pair")
def model_only(points, distance, iterations, seed):
    return fit_plane_ransac(points, distance, iterations, seed)[0]


@wrong("my_fit_plane", "returned_none", "returned None")
def plane_none(points, distance, iterations, seed):
    fit_plane_ransac(points, distance, iterations, seed)


@wrong("my_fit_plane", "list_not_tuple", "you returned a list [model, inliers]")
def pair_as_a_list(points, distance, iterations, seed):
    return list(fit_plane_ransac(points, distance, iterations, seed))


# --- 04 clusters from neighbour pairs ----------------------------------------------------------

def components(points, tolerance):
    pairs = cKDTree(points).query_pairs(tolerance, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(points),) * 2)
    return connected_components(graph, directed=False)[1]


def size_filter(comp, keep):
    sizes = np.bincount(comp)
    ok = keep(sizes)
    new = np.full(len(sizes), -1)
    new[ok] = np.arange(ok.sum())
    return new[comp]


@wrong("my_cluster_labels", "no_size_filter", "filter the clusters by size")
def no_size_filter(points, tolerance, min_size, max_size):
    return components(points, tolerance)


@wrong("my_cluster_labels", "no_min_size", "smaller than min_size")
def no_min_size(points, tolerance, min_size, max_size):
    return size_filter(components(points, tolerance), lambda s: s <= max_size)


@wrong("my_cluster_labels", "no_max_size", "larger than max_size")
def no_max_size(points, tolerance, min_size, max_size):
    return size_filter(components(points, tolerance), lambda s: s >= min_size)


@wrong("my_cluster_labels", "exclusive_sizes", "bounds are inclusive")
def exclusive_sizes(points, tolerance, min_size, max_size):
    return size_filter(components(points, tolerance), lambda s: (s > min_size) & (s < max_size))


@wrong("my_cluster_labels", "tolerance_halved", "not tolerance / 2")
def tolerance_as_diameter(points, tolerance, min_size, max_size):
    return size_filter(components(points, tolerance / 2), lambda s: (s >= min_size) & (s <= max_size))


@wrong("my_cluster_labels", "tolerance_doubled", "not 2 * tolerance")
def tolerance_doubled(points, tolerance, min_size, max_size):
    return size_filter(components(points, 2 * tolerance), lambda s: (s >= min_size) & (s <= max_size))


@wrong("my_cluster_labels", "squared_tolerance", "not with tolerance ** 2")
def squared_tolerance(points, tolerance, min_size, max_size):
    return size_filter(components(points, tolerance ** 2), lambda s: (s >= min_size) & (s <= max_size))


@wrong("my_cluster_labels", "clusters_split", "grow each cluster")
def one_ball_per_seed(points, tolerance, min_size, max_size):
    tree = cKDTree(points)
    labels = np.full(len(points), -1)
    k = 0
    for i in range(len(points)):
        if labels[i] >= 0:
            continue
        near = np.asarray(tree.query_ball_point(points[i], tolerance))
        labels[near[labels[near] < 0]] = k
        k += 1
    return size_filter(labels, lambda s: (s >= min_size) & (s <= max_size))


@wrong("my_cluster_labels", "no_noise_label", "get -1")
def zero_for_noise(points, tolerance, min_size, max_size):
    return size_filter(components(points, tolerance), lambda s: (s >= min_size) & (s <= max_size)) + 1


@wrong("my_cluster_labels", "list_of_clusters", "not a list of clusters")
def list_of_clusters(points, tolerance, min_size, max_size):
    labels = euclidean_clusters(points, tolerance, min_size, max_size)
    return [np.flatnonzero(labels == k) for k in range(labels.max() + 1)]


# --- 05 normal histogram --------------------------------------------------------------------------

def _hist(normals, bins, rng=(-1, 1), **kw):
    return np.concatenate([np.histogram(normals[:, i], bins=bins, range=rng, **kw)[0]
                           for i in range(3)]).astype(float)


@wrong("my_normal_histogram", "not_normalised", "divide each component")
def raw_counts(n, b):
    return _hist(n, b)


@wrong("my_normal_histogram", "normalised_together", "on its own")
def normalised_together(n, b):
    return _hist(n, b) / _hist(n, b).sum()


@wrong("my_normal_histogram", "normalised_by_max", "not by the largest")
def normalised_by_max(n, b):
    return _hist(n, b) / _hist(n, b).reshape(3, b).max(axis=1).repeat(b)


@wrong("my_normal_histogram", "range_0_1", "use range=(-1, 1)")
def range_0_1(n, b):
    return _hist(n, b, (0, 1)) / len(n)


@wrong("my_normal_histogram", "no_range", "without it the bins span")
def no_range(n, b):
    return np.concatenate([np.histogram(n[:, i], bins=b)[0] for i in range(3)]) / len(n)


@wrong("my_normal_histogram", "density", "density=True divides by the bin width")
def density(n, b):
    return np.concatenate([np.histogram(n[:, i], bins=b, range=(-1, 1), density=True)[0] for i in range(3)])


@wrong("my_normal_histogram", "rows_not_columns", "the components are the columns")
def rows_not_columns(n, b):
    return np.concatenate([np.histogram(n[i], bins=b, range=(-1, 1))[0] for i in range(3)]) / 3


@wrong("my_normal_histogram", "rows_not_columns", "the components are the columns")
def rows_divided_by_n(n, b):
    # The wrong axis, divided by N as the prose asks: each "component" is one normal's three numbers.
    return np.concatenate([np.histogram(n[i], bins=b, range=(-1, 1))[0] for i in range(3)]) / len(n)


@wrong("my_normal_histogram", "histogram_per_row", "the components are the columns")
def histogram_of_each_row(n, b):
    return np.concatenate([np.histogram(row, bins=b, range=(-1, 1))[0] for row in n]) / len(n)


@wrong("my_normal_histogram", "abs_components", "do not take abs")
def abs_components(n, b):
    return np.concatenate([np.histogram(np.abs(n[:, i]), bins=b, range=(-1, 1))[0] for i in range(3)]) / len(n)


@wrong("my_normal_histogram", "not_flat", "one flat array")
def stacked_2d(n, b):
    return np.stack([np.histogram(n[:, i], bins=b, range=(-1, 1))[0] / len(n) for i in range(3)])


@wrong("my_normal_histogram", "one_histogram", "one histogram per component")
def one_histogram(n, b):
    return np.histogram(n.ravel(), bins=b, range=(-1, 1))[0] / n.size


@wrong("my_normal_histogram", "returned_none", "returned None")
def histogram_none(n, b):
    return None


# --- 06 confusion matrix ---------------------------------------------------------------------------

def counts(y_true, y_pred, k):
    m = np.zeros((k, k))
    np.add.at(m, (y_true, y_pred), 1)
    return m


def rows(m):
    s = m.sum(axis=1, keepdims=True)
    return np.divide(m, s, out=np.zeros_like(m), where=s > 0)


@wrong("my_confusion_matrix", "transposed", "rows are the TRUE class")
def transposed(y_true, y_pred, k):
    return rows(counts(y_pred, y_true, k))


@wrong("my_confusion_matrix", "not_normalised", "divide each row")
def not_normalised(y_true, y_pred, k):
    return counts(y_true, y_pred, k)


@wrong("my_confusion_matrix", "normalised_by_total", "not by all the views")
def by_total(y_true, y_pred, k):
    m = counts(y_true, y_pred, k)
    return m / m.sum()


@wrong("my_confusion_matrix", "normalised_columns", "not each column")
def by_columns(y_true, y_pred, k):
    m = counts(y_true, y_pred, k)
    s = m.sum(axis=0, keepdims=True)
    return np.divide(m, s, out=np.zeros_like(m), where=s > 0)


@wrong("my_confusion_matrix", "buffered_increment", "counts each (true, predicted) pair only once")
def buffered_increment(y_true, y_pred, k):
    m = np.zeros((k, k))
    m[y_true, y_pred] += 1
    return rows(m)


@wrong("my_confusion_matrix", "nan_rows", "instead of NaN")
def nan_rows(y_true, y_pred, k):
    m = counts(y_true, y_pred, k)
    with np.errstate(invalid="ignore"):
        return m / m.sum(axis=1, keepdims=True)


@wrong("my_confusion_matrix", "size_from_labels", "size it from n_classes")
def size_from_labels(y_true, y_pred, k):
    from sklearn.metrics import confusion_matrix
    return confusion_matrix(y_true, y_pred, normalize="true")[: len(np.unique(y_true)), : len(np.unique(y_true))]


@wrong("my_confusion_matrix", "one_based", "no 1-based indexing")
def one_based(y_true, y_pred, k):
    return rows(counts(y_true + 1, y_pred + 1, k + 1))


@wrong("my_confusion_matrix", "scalar", "not one number")
def accuracy_only(y_true, y_pred, k):
    return np.mean(y_true == y_pred)


# --- 07 pick request -------------------------------------------------------------------------------------

def pose(p, q=(0.0, 0.0, 0.0, 1.0)):
    return {"position": {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])},
            "orientation": dict(zip("xyzw", (float(v) for v in q)))}


def request(scene, name, centroid, box, place, **change):
    r = {"test_scene_num": int(scene), "arm_name": box.arm, "object_name": name,
         "pick_pose": pose(centroid), "place_pose": pose(place)}
    r.update(change)
    return r


@wrong("my_pick_request", "arm_from_group", "not the box's group")
def arm_from_group(scene, name, centroid, box, place):
    return request(scene, name, centroid, box, place, arm_name=box.group)


@wrong("my_pick_request", "arm_swapped", "not the other arm")
def arm_by_colour_guess(scene, name, centroid, box, place):
    return request(scene, name, centroid, box, place, arm_name="right" if box.group == "red" else "left")


@wrong("my_pick_request", "numpy_numbers", "cannot write NumPy numbers")
def numpy_numbers(scene, name, centroid, box, place):
    p = {"position": dict(zip("xyz", centroid)), "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}
    return request(scene, name, centroid, box, place, pick_pose=p)


@wrong("my_pick_request", "zero_quaternion", "all-zero quaternion")
def zero_quaternion(scene, name, centroid, box, place):
    return request(scene, name, centroid, box, place, pick_pose=pose(centroid, (0, 0, 0, 0)))


@wrong("my_pick_request", "scalar_first", "the scalar last")
def scalar_first(scene, name, centroid, box, place):
    return request(scene, name, centroid, box, place, place_pose=pose(place, (1, 0, 0, 0)))


@wrong("my_pick_request", "poses_swapped", "the poses are swapped")
def poses_swapped(scene, name, centroid, box, place):
    return request(scene, name, centroid, box, place, pick_pose=pose(place), place_pose=pose(centroid))


@wrong("my_pick_request", "pose_as_list", "not lists")
def pose_as_list(scene, name, centroid, box, place):
    return request(scene, name, centroid, box, place,
                   pick_pose={"position": [float(v) for v in centroid], "orientation": [0.0, 0.0, 0.0, 1.0]})


@wrong("my_pick_request", "scene_num", "as an int")
def scene_as_string(scene, name, centroid, box, place):
    return request(scene, name, centroid, box, place, test_scene_num=str(scene))


@wrong("my_pick_request", "missing_key", "has no 'arm_name'")
def arm_key_misnamed(scene, name, centroid, box, place):
    r = request(scene, name, centroid, box, place)
    r["arm"] = r.pop("arm_name")
    return r


@wrong("my_pick_request", "pick_position", "the cluster's centroid")
def pick_at_box_centre(scene, name, centroid, box, place):
    return request(scene, name, centroid, box, place, pick_pose=pose(box.position))


# --- 08 grasp width and yaw --------------------------------------------------------------------------

def principal(points):
    xy = points[:, :2] - points[:, :2].mean(axis=0)
    vecs = np.linalg.eigh(np.cov(xy.T))[1]
    return xy, vecs[:, 0], vecs[:, 1]


@wrong("my_grasp_width_yaw", "long_side", "close across the NARROW side")
def eigh_order_misread(points):
    xy, short, long = principal(points)        # takes the last eigenvector for the short axis
    a = xy @ long
    return np.ptp(a), np.arctan2(long[1], long[0])


@wrong("my_grasp_width_yaw", "yaw_of_long_axis", "not the long one")
def yaw_of_long_axis(points):
    xy, short, long = principal(points)
    return np.ptp(xy @ short), np.arctan2(long[1], long[0])


@wrong("my_grasp_width_yaw", "axis_aligned", "not world x and y")
def axis_aligned(points):
    ext = np.ptp(points[:, :2], axis=0)
    return ext.min(), 0.0 if ext[0] <= ext[1] else np.pi / 2


@wrong("my_grasp_width_yaw", "degrees", "in radians")
def yaw_in_degrees(points):
    xy, short, _ = principal(points)
    return np.ptp(xy @ short), np.degrees(np.arctan2(short[1], short[0]))


@wrong("my_grasp_width_yaw", "std_not_extent", "not their standard deviation")
def std_width(points):
    xy, short, _ = principal(points)
    return (xy @ short).std(), np.arctan2(short[1], short[0])


@wrong("my_grasp_width_yaw", "half_width", "not half of it")
def half_width(points):
    xy, short, _ = principal(points)
    return np.ptp(xy @ short) / 2, np.arctan2(short[1], short[0])


@wrong("my_grasp_width_yaw", "millimetres", "in metres")
def width_mm(points):
    xy, short, _ = principal(points)
    return 1000 * np.ptp(xy @ short), np.arctan2(short[1], short[0])


@wrong("my_grasp_width_yaw", "pca_3d", "x and y only")
def pca_3d(points):
    c = points - points.mean(axis=0)
    vecs = np.linalg.eigh(np.cov(c.T))[1]
    short = vecs[:, 1]                         # "the middle one must be the short side"
    return np.ptp(c @ short), np.arctan2(short[1], short[0])


@wrong("my_grasp_width_yaw", "not_a_pair", "return two numbers")
def width_only(points):
    xy, short, _ = principal(points)
    return np.ptp(xy @ short)


# --- 09 unknown-object threshold -----------------------------------------------------------------------

def own_class(held, held_labels, reference, ref_labels, metric="cityblock"):
    d = cdist(held, reference, metric=metric)
    return np.where(held_labels[:, None] == ref_labels[None, :], d, np.nan)


@wrong("my_novelty_threshold", "euclidean", "L1 (city-block)")
def euclidean(held, hl, ref, rl, q):
    return np.quantile(np.nanmin(own_class(held, hl, ref, rl, "euclidean"), axis=1), q)


@wrong("my_novelty_threshold", "squared_euclidean", "not the squared Euclidean")
def squared_euclidean(held, hl, ref, rl, q):
    return np.quantile(np.nanmin(own_class(held, hl, ref, rl, "sqeuclidean"), axis=1), q)


@wrong("my_novelty_threshold", "any_class", "its OWN class")
def any_class(held, hl, ref, rl, q):
    return np.quantile(cdist(held, ref, metric="cityblock").min(axis=1), q)


@wrong("my_novelty_threshold", "mean_distance", "not the mean distance")
def mean_distance(held, hl, ref, rl, q):
    return np.quantile(np.nanmean(own_class(held, hl, ref, rl), axis=1), q)


@wrong("my_novelty_threshold", "farthest_reference", "not the farthest")
def farthest(held, hl, ref, rl, q):
    return np.quantile(np.nanmax(own_class(held, hl, ref, rl), axis=1), q)


@wrong("my_novelty_threshold", "percentile_of_fraction", "np.percentile takes percent")
def percentile_of_fraction(held, hl, ref, rl, q):
    return np.percentile(np.nanmin(own_class(held, hl, ref, rl), axis=1), q)


@wrong("my_novelty_threshold", "max_not_quantile", "not their maximum")
def maximum(held, hl, ref, rl, q):
    return np.nanmin(own_class(held, hl, ref, rl), axis=1).max()


@wrong("my_novelty_threshold", "mean_not_quantile", "not their mean")
def mean_threshold(held, hl, ref, rl, q):
    return np.nanmin(own_class(held, hl, ref, rl), axis=1).mean()


@wrong("my_novelty_threshold", "median_not_quantile", "not the median")
def median_threshold(held, hl, ref, rl, q):
    return np.median(np.nanmin(own_class(held, hl, ref, rl), axis=1))


@wrong("my_novelty_threshold", "not_one_number", "return one number")
def distances_not_threshold(held, hl, ref, rl, q):
    return np.nanmin(own_class(held, hl, ref, rl), axis=1)


def _rotation(quaternion):
    from scipy.spatial.transform import Rotation
    return Rotation.from_quat(quaternion)


@wrong("my_tilt_degrees", "radians", "not radians")
def tilt_in_radians(q):
    return np.arccos(np.clip(_rotation(q).as_matrix()[2, 2], -1, 1))


@wrong("my_tilt_degrees", "rotation_angle", "turn about the vertical")
def whole_rotation_angle(q):
    return np.degrees(2 * np.arccos(min(abs(q[3]), 1.0)))


@wrong("my_tilt_degrees", "scalar_first", "the scalar part comes last")
def scalar_first(q):
    w, x, y, z = q
    return np.degrees(np.arccos(np.clip(1 - 2 * (x * x + y * y), -1, 1)))


@wrong("my_tilt_degrees", "roll_only", "not one Euler angle")
def roll_only(q):
    return np.degrees(abs(_rotation(q).as_euler("xyz")[0]))


@wrong("my_tilt_degrees", "cosine", "cosine of the tilt")
def cosine_of_tilt(q):
    return _rotation(q).as_matrix()[2, 2]


@wrong("my_tilt_degrees", "absolute_cosine", "upside down is 180 degrees")
def absolute_cosine(q):
    return np.degrees(np.arccos(min(abs(_rotation(q).as_matrix()[2, 2]), 1.0)))


@wrong("my_tilt_degrees", "not_one_number", "return one number")
def tilt_twice(q):
    t = np.degrees(np.arccos(np.clip(_rotation(q).as_matrix()[2, 2], -1, 1)))
    return np.array([t, t])


# --- the tests -------------------------------------------------------------------------------------------

# --- 11 the mean colour of each grid cell ------------------------------------------------------

def _grid_index(points, cells, centre=None, extent=None, clip=True):
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre = (lo + hi) / 2 if centre is None else centre
    extent = (hi - lo).max() if extent is None else extent
    index = np.floor(((points - centre) / extent + 0.5) * cells).astype(int)
    return np.clip(index, 0, cells - 1) if clip else index


def _cell_means(index, colors, cells, per_cell=True):
    counts = np.zeros((cells,) * 3)
    sums = np.zeros((3,) + (cells,) * 3)
    np.add.at(counts, tuple(index.T), 1)
    for c in range(3):
        np.add.at(sums[c], tuple(index.T), colors[:, c])
    if not per_cell:
        return sums / len(index)
    return np.where(counts > 0, sums / np.maximum(counts, 1), 0.0)


@wrong("my_colour_grid", "sums", "not sums")
def colour_grid_sums(points, colors, cells):
    index = _grid_index(points, cells)
    sums = np.zeros((3,) + (cells,) * 3)
    for c in range(3):
        np.add.at(sums[c], tuple(index.T), colors[:, c])
    return sums


@wrong("my_colour_grid", "divided_by_all", "not by all the cluster's points")
def colour_grid_divided_by_all_points(points, colors, cells):
    return _cell_means(_grid_index(points, cells), colors, cells, per_cell=False)


@wrong("my_colour_grid", "last_point_wins", "keeps only the last point")
def colour_grid_by_assignment(points, colors, cells):
    i, j, k = _grid_index(points, cells).T
    grid = np.zeros((3, cells, cells, cells))
    grid[:, i, j, k] = colors.T
    return grid


@wrong("my_colour_grid", "per_axis_scale", "LONGEST side")
def colour_grid_each_axis_scaled(points, colors, cells):
    lo, hi = points.min(axis=0), points.max(axis=0)
    return _cell_means(_grid_index(points, cells, extent=hi - lo), colors, cells)


@wrong("my_colour_grid", "centroid", "middle of the bounding box")
def colour_grid_centred_on_the_mean(points, colors, cells):
    return _cell_means(_grid_index(points, cells, centre=points.mean(axis=0)), colors, cells)


@wrong("my_colour_grid", "axes_reversed", "x and z swapped")
def colour_grid_z_first(points, colors, cells):
    return _cell_means(_grid_index(points, cells)[:, ::-1], colors, cells)


@wrong("my_colour_grid", "far_face_dropped", "clip the index")
def colour_grid_without_the_far_faces(points, colors, cells):
    index = _grid_index(points, cells, clip=False)    # those outside the cells by rounding are dropped too
    inside = np.all((index >= 0) & (index < cells), axis=1)
    return _cell_means(index[inside], colors[inside], cells)


@wrong("my_colour_grid", "nan_empty", "not NaN")
def colour_grid_nan_in_empty_cells(points, colors, cells):
    index = _grid_index(points, cells)
    counts, sums = np.zeros((cells,) * 3), np.zeros((3,) + (cells,) * 3)
    np.add.at(counts, tuple(index.T), 1)
    for c in range(3):
        np.add.at(sums[c], tuple(index.T), colors[:, c])
    with np.errstate(invalid="ignore"):
        return sums / counts                          # 0 / 0 in the empty cells


@wrong("my_colour_grid", "channels_last", "channel comes first")
def colour_grid_channels_last(points, colors, cells):
    return np.moveaxis(_cell_means(_grid_index(points, cells), colors, cells), 0, -1)


_FAILURES = {}


def failure(exercise, fn) -> ExerciseFailed:
    """What the grader raises for a wrong answer (each wrong answer graded once per session)."""
    if (exercise, fn) not in _FAILURES:
        with pytest.raises(ExerciseFailed) as exc:
            grader(exercise)(fn)
        _FAILURES[exercise, fn] = exc.value
    return _FAILURES[exercise, fn]


# --- 12 an SDF pose as a transform -----------------------------------------------------------

def _rot(axis, a):
    return Rotation.from_euler("xyz"[axis], a).as_matrix()


def _transform(R, t):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


@wrong("my_sdf_pose", "rotation_order", "Rz(yaw) @ Ry(pitch) @ Rx(roll)")
def pose_rotation_in_reading_order(pose):
    x, y, z, r, p, w = pose
    return _transform(_rot(0, r) @ _rot(1, p) @ _rot(2, w), [x, y, z])


@wrong("my_sdf_pose", "transposed", "transpose")
def pose_rotation_transposed(pose):
    x, y, z, r, p, w = pose
    return _transform((_rot(2, w) @ _rot(1, p) @ _rot(0, r)).T, [x, y, z])


@wrong("my_sdf_pose", "degrees", "radians")
def pose_angles_as_degrees(pose):
    x, y, z, *angles = pose
    r, p, w = np.radians(angles)
    return _transform(_rot(2, w) @ _rot(1, p) @ _rot(0, r), [x, y, z])


@wrong("my_sdf_pose", "translation_in_bottom_row", "last column")
def pose_translation_in_the_bottom_row(pose):
    x, y, z, r, p, w = pose
    T = _transform(_rot(2, w) @ _rot(1, p) @ _rot(0, r), [0, 0, 0])
    T[3, :3] = x, y, z
    return T


@wrong("my_sdf_pose", "no_translation", "is the translation")
def pose_without_translation(pose):
    _, _, _, r, p, w = pose
    return _transform(_rot(2, w) @ _rot(1, p) @ _rot(0, r), [0, 0, 0])


@wrong("my_sdf_pose", "negated_angles", "right-hand rule")
def pose_angles_negated(pose):
    x, y, z, r, p, w = pose
    return _transform(_rot(2, -w) @ _rot(1, -p) @ _rot(0, -r), [x, y, z])


@wrong("my_sdf_pose", "not_4x4", "(4, 4)")
def pose_as_a_3x4(pose):
    x, y, z, r, p, w = pose
    return _transform(_rot(2, w) @ _rot(1, p) @ _rot(0, r), [x, y, z])[:3]


# every wrong answer above, registered by @wrong (this line comes after the last of them)
CASES = [(ex, fn, mistake, hint) for ex in WRONG for fn, mistake, hint in WRONG[ex]]


def test_every_exercise_has_six_wrong_answers_with_their_own_hints():
    assert {e.function for e in EXERCISES} == set(WRONG)
    notebooks = {p.name[:2] for p in (Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb")}
    assert {e.notebook[:2] for e in EXERCISES} == notebooks     # an exercise in every notebook
    for ex, cases in WRONG.items():
        named = {m for _, m, _ in cases if m not in ("other", "returned_none", "wrong_shape")}
        assert len(named) >= 6, (ex, named)


@pytest.mark.parametrize("exercise, fn, mistake, hint", CASES, ids=[f"{c[0]}-{c[1].__name__}" for c in CASES])
def test_grader_names_the_mistake(exercise, fn, mistake, hint):
    exc = failure(exercise, fn)
    assert exc.mistake == mistake, str(exc)
    assert hint in str(exc)
    if mistake != "other":
        assert "expected [" not in str(exc), "a named mistake gets a hint, not raw numbers"


@pytest.mark.parametrize("exercise", sorted(WRONG))
def test_each_mistake_has_its_own_hint(exercise):
    """Different mistakes of one exercise never get the same message."""
    messages = {}
    for fn, mistake, _ in WRONG[exercise]:
        messages.setdefault(mistake, set()).add(str(failure(exercise, fn)))
    flat = [(m, msg) for m, msgs in messages.items() for msg in msgs]
    for m, msg in flat:
        assert not any(msg == other for o, other in flat if o != m), (m, msg)


@pytest.mark.parametrize("exercise", [e.function for e in EXERCISES])
def test_reference_solution_passes(exercise, capsys):
    assert grader(exercise)(solutions.load(exercise)) is True
    assert "all checks passed" in capsys.readouterr().out


def test_other_right_answers_pass():
    # Different but right ways to write them.
    assert exercises.grade_normal_histogram(lambda n, b: _hist(n, b) / len(n))
    assert exercises.grade_radius_outlier(   # the min_points-th nearest other point within the radius
        lambda p, r, m: cKDTree(p).query(p, k=m + 1)[0][:, m] <= r)
    assert exercises.grade_cluster_labels(   # numbered otherwise: the package's labels shifted by 7
        lambda p, t, lo, hi: np.where((lab := euclidean_clusters(p, t, lo, hi)) >= 0, lab + 7, -1))
    assert exercises.grade_plane_fit(        # refit to the inliers, and the inliers counted again
        lambda p, d, i, s: fit_plane_ransac(p, d, i, s))
    assert exercises.grade_grasp_width_yaw(  # the yaw pointing the other way along the same axis
        lambda p: (solutions.load("my_grasp_width_yaw")(p)[0], solutions.load("my_grasp_width_yaw")(p)[1] + np.pi))
    assert exercises.grade_confusion_matrix(
        lambda t, p, k: __import__("sklearn.metrics").metrics.confusion_matrix(t, p, labels=range(k), normalize="true"))


@pytest.mark.parametrize("exercise, references", [
    ("my_depth_to_points", [depth_to_points]),
    ("my_fit_plane", [fit_plane_ransac]),
    ("my_cluster_labels", [euclidean_clusters]),
    ("my_normal_histogram", [normal_histogram]),
    ("my_grasp_width_yaw", [object_box]),
    ("my_novelty_threshold", [fit_novelty, nearest_reference]),
    ("my_tilt_degrees", [tilt_degrees]),
    ("my_sdf_pose", [sdf_transform]),
    ("my_colour_grid", [colour_grid, occupancy_colour_grid]),
] + [(e.function, [getattr(solutions, e.function)]) for e in EXERCISES])
def test_grader_refuses_the_package_function(exercise, references):
    import functools
    for ref in references:
        with pytest.raises(ExerciseFailed) as exc:
            grader(exercise)(ref)
        assert exc.value.mistake == "package_reference"
        wrapped = functools.wraps(ref)(lambda *a: ref(*a))
        with pytest.raises(ExerciseFailed, match="package's own"):
            grader(exercise)(wrapped)


@pytest.mark.parametrize("exercise", [e.function for e in EXERCISES])
def test_unfinished_stub_raises_not_implemented(exercise):
    def stub(*args):
        raise NotImplementedError("your code here")
    with pytest.raises(NotImplementedError):
        grader(exercise)(stub)


def test_plane_grader_catches_stale_inliers_on_the_noisy_table():
    """The refit with the old mask only shows where many points lie near the
    threshold: the third, noisier table is there for it."""
    from workbook.exercises._plane import _plane_case
    points, _, _ = _plane_case(2, 0.006)
    model, inliers = refit_with_old_mask(points, 0.01, 200, 2)
    assert (inliers != (point_plane_distance(points, model) < 0.01)).sum() > 0
    points, _, _ = _plane_case(0, 0.002)
    model, inliers = refit_with_old_mask(points, 0.01, 200, 0)
    assert (inliers == (point_plane_distance(points, model) < 0.01)).all()


def test_graders_work_without_the_solutions_module(monkeypatch):
    """An instructor may hand out the package without the reference solutions."""
    import sys
    monkeypatch.setitem(sys.modules, "workbook.exercises.solutions", None)   # import now raises ImportError
    fn = solutions.load("my_confusion_matrix")
    assert exercises.grade_confusion_matrix(fn)
    with pytest.raises(ExerciseFailed, match="package's own"):
        exercises.grade_normal_histogram(normal_histogram)


# Answers that are not realistic mistakes but reach the graders' other checks.
OTHER_BRANCHES = [
    ("my_depth_to_points", lambda d, K: depth_to_points(d, K)[:-1], "wrong_count"),
    ("my_depth_to_points", "not a function", "not_a_function"),
    ("my_radius_outlier", lambda p, r, m: (cKDTree(p).query_ball_point(p, r, return_length=True) > m).astype(float),
     "not_bool"),
    ("my_radius_outlier", lambda p, r, m: np.ones(len(p) - 1, bool), "wrong_length"),
    ("my_fit_plane", lambda p, d, i, s: (fit_plane_ransac(p, d, i, s)[0][:3], fit_plane_ransac(p, d, i, s)[1]),
     "model_shape"),
    ("my_cluster_labels", lambda p, t, lo, hi: euclidean_clusters(p, t, lo, hi).astype(float), "not_int"),
    ("my_cluster_labels", lambda p, t, lo, hi: euclidean_clusters(p, t, lo, hi)[:-1], "wrong_length"),
    ("my_cluster_labels", lambda p, t, lo, hi: np.zeros(len(p), int), "other"),
    ("my_normal_histogram", lambda n, b: _hist(n, b)[:-1] / len(n), "wrong_length"),
    ("my_confusion_matrix", lambda t, p, k: np.eye(k), "other"),
    ("my_confusion_matrix", lambda t, p, k: np.zeros((k, 2)), "wrong_shape"),
    ("my_pick_request", lambda *a: [request(*a)], "not_a_dict"),
    ("my_pick_request", lambda s, n, c, b, p: request(s, n, c, b, p, object_name="box"), "object_name"),
    ("my_pick_request", lambda s, n, c, b, p: request(s, n, c, b, p, arm_name="both"), "arm_name"),
    ("my_pick_request", lambda s, n, c, b, p: request(s, n, c, b, p, place_pose=pose(np.zeros(3))), "place_position"),
    ("my_pick_request", lambda s, n, c, b, p: request(s, n, c, b, p, pick_pose=pose(c, (0, 0, 1, 0))), "orientation"),
    ("my_pick_request", lambda s, n, c, b, p: request(s, n, c, b, p, pick_pose={"position": pose(c)["position"]}),
     "pose_layout"),
    ("my_pick_request", lambda s, n, c, b, p: request(s, n, c, b, p, pick_pose={
        "position": {"X": 0.0, "Y": 0.0, "Z": 0.0}, "orientation": pose(c)["orientation"]}), "pose_keys"),
    ("my_pick_request", lambda s, n, c, b, p: request(s, n, c, b, p, score=1.0), "extra_keys"),
    ("my_grasp_width_yaw", lambda p: (0.5, 0.0), "width"),
    ("my_grasp_width_yaw", lambda p: (solutions.load("my_grasp_width_yaw")(p)[0], 0.3), "yaw"),
    ("my_novelty_threshold", lambda *a: "high", "not_a_number"),
    ("my_novelty_threshold", lambda *a: 0.123, "other"),
    ("my_colour_grid", lambda p, c, n: np.zeros((3, n, n)), "wrong_shape"),
    ("my_colour_grid", lambda p, c, n: np.full((3, n, n, n), 0.5), "other"),
]


@pytest.mark.parametrize("exercise, fn, mistake", OTHER_BRANCHES, ids=[f"{e}-{m}" for e, _, m in OTHER_BRANCHES])
def test_graders_other_checks(exercise, fn, mistake):
    with pytest.raises(ExerciseFailed) as exc:
        grader(exercise)(fn)
    assert exc.value.mistake == mistake, str(exc.value)


NOTEBOOK_PATHS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))


@pytest.mark.parametrize("path", NOTEBOOK_PATHS, ids=lambda p: p.name)
def test_the_exercise_is_the_notebook_s_last_part(path):
    """A notebook's main line ends with its exercise: from the '### Exercise'
    heading on, no section of the lesson follows, only 'What's next' as the
    main line's last cell; an optional part ('## Going further') may follow
    it (issue 31, Build 8)."""
    import json
    cells = json.loads(path.read_text())["cells"]
    text = ["".join(c["source"]) if c["cell_type"] == "markdown" else "" for c in cells]
    further = [i for i, t in enumerate(text) if t.startswith("## Going further")]
    main = text[:further[0]] if further else text
    starts = [i for i, t in enumerate(main) if t.startswith("### Exercise")]
    assert len(starts) == 1, f"{path.name}: {len(starts)} '### Exercise' headings in the main line"
    headings = [line for t in main[starts[0]:] for line in t.splitlines() if line.startswith("## ")]
    assert headings in ([], ["## What's next"]), (path.name, headings)
    assert not headings or main[-1].startswith("## What's next"), f"{path.name}: 'What's next' is not last"
