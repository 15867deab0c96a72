"""The package's own answer to each exercise, under the learner's signature, for grading outside the learner's kernel."""
from __future__ import annotations

import numpy as np
from sklearn.metrics import confusion_matrix

from ..learning import nearest_reference
from ..perception import euclidean_clusters, fit_plane_ransac, normal_histogram
from ..sim import depth_to_points, tilt_degrees
from ._colour_grid import colour_grid
from ._filtering import expected_keep
from ._grasp import reference as grasp_reference
from ._pose import sdf_transform
from ._requests import expected_request


def _radius_outlier(points, radius, min_points):
    return expected_keep(points, radius, min_points)


def _confusion_matrix(y_true, y_pred, n_classes):
    return confusion_matrix(y_true, y_pred, labels=np.arange(n_classes), normalize="true")


def _pick_request(test_scene_num, object_name, centroid, box, place):
    return expected_request(test_scene_num, object_name, centroid, box, place)


def _grasp_width_yaw(points):
    return grasp_reference(points)


def _novelty_threshold(held, held_labels, reference, ref_labels, quantile):
    return float(np.quantile(nearest_reference(held, held_labels, reference, ref_labels), quantile))


# The learner's function name -> the package's answer, and the package names whose use in a solution cell
# means the answer is the package's own.
REFERENCES = {
    "my_depth_to_points": (lambda depth, K: depth_to_points(depth, K), ("depth_to_points",)),
    "my_radius_outlier": (_radius_outlier, ("remove_radius_outlier",)),
    "my_fit_plane": (lambda points, distance, iterations, seed: fit_plane_ransac(points, distance, iterations, seed),
                     ("fit_plane_ransac", "open3d_plane", "ransac_plane", "segment_plane")),
    "my_cluster_labels": (lambda points, tolerance, min_size, max_size:
                          euclidean_clusters(points, tolerance, min_size, max_size),
                          ("euclidean_clusters", "dbscan_clusters", "cluster_dbscan")),
    "my_normal_histogram": (lambda normals, bins: normal_histogram(normals, bins), ("normal_histogram",)),
    "my_confusion_matrix": (_confusion_matrix, ("confusion_matrix",)),
    "my_pick_request": (_pick_request, ("expected_request", "plan_requests")),
    "my_grasp_width_yaw": (_grasp_width_yaw, ("object_box",)),
    "my_novelty_threshold": (_novelty_threshold, ("fit_novelty", "nearest_reference")),
    "my_tilt_degrees": (lambda quaternion: tilt_degrees(quaternion), ("tilt_degrees",)),
    "my_colour_grid": (lambda points, colors, cells: colour_grid(points, colors, cells),
                       ("colour_grid", "occupancy_colour_grid", "grid_features")),
    "my_sdf_pose": (lambda pose: sdf_transform(pose), ("sdf_transform", "pose_matrix", "rpy_matrix", "make_transform")),
}
# Names in a solution cell that reach the reference solutions, the package, its source, the grading
# machinery in the kernel or the kernel's own namespace (any solution cell of a notebook can tamper with
# the others' answers, so these count in every one).
FORBIDDEN = ("solutions", "workbook", "grading", "_wb_answer", "_answer", "_exchange", "getsource", "__file__",
             "__code__", "__globals__", "__import__", "importlib", "__builtins__", "builtins", "sys", "gc", "inspect",
             "open", "read_text", "read_bytes", "globals", "vars", "locals", "__dict__", "__class__", "__subclasses__",
             "__base__", "__bases__", "__mro__", "ctypes", "setprofile", "settrace")
