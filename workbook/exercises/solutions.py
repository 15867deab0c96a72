"""Reference solutions of the notebooks' exercises, for instructors.

Each function is written as a learner would write it in the notebook's
solution cell, under the stub's name, importing what it needs inside its
body, so that its source (`solution_source`) can replace the stub as it is:
`python -m workbook.grading solve OUT_DIR` writes solved copies of the
notebooks that way. The graders refuse these function objects (and the
package's own functions) passed as an answer; `load` makes a fresh copy from
the source, as a notebook cell would define it.
"""
from __future__ import annotations

import inspect


def my_depth_to_points(depth, K):
    import numpy as np
    v, u = np.nonzero(np.isfinite(depth) & (depth > 0))   # row-major: v the row, u the column
    z = depth[v, u]
    x = (u - K[0, 2]) * z / K[0, 0]
    y = (v - K[1, 2]) * z / K[1, 1]
    return np.column_stack([x, y, z])


def my_radius_outlier(points, radius, min_points):
    from scipy.spatial import cKDTree
    counts = cKDTree(points).query_ball_point(points, radius, return_length=True)
    return counts - 1 >= min_points          # the count includes the point itself


def my_fit_plane(points, distance, iterations, seed):
    import numpy as np
    rng = np.random.default_rng(seed)
    best, best_count = None, -1
    for _ in range(iterations):
        p0, p1, p2 = points[rng.choice(len(points), 3, replace=False)]
        normal = np.cross(p1 - p0, p2 - p0)
        length = np.linalg.norm(normal)
        if length < 1e-12:                      # the three points are in a line
            continue
        normal /= length
        model = np.append(normal, -normal @ p0)
        count = np.count_nonzero(np.abs(points @ model[:3] + model[3]) < distance)
        if count > best_count:
            best, best_count = model, count
    return best, np.abs(points @ best[:3] + best[3]) < distance


def my_cluster_labels(points, tolerance, min_size, max_size):
    import numpy as np
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree
    pairs = cKDTree(points).query_pairs(tolerance, output_type="ndarray")
    n = len(points)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, component = connected_components(graph, directed=False)
    sizes = np.bincount(component)
    keep = (sizes >= min_size) & (sizes <= max_size)
    new_id = np.full(len(sizes), -1)
    new_id[keep] = np.arange(keep.sum())
    return new_id[component]


def my_normal_histogram(normals, bins):
    import numpy as np
    return np.concatenate([np.histogram(normals[:, i], bins=bins, range=(-1, 1))[0] / len(normals)
                           for i in range(3)])


def my_confusion_matrix(y_true, y_pred, n_classes):
    import numpy as np
    counts = np.zeros((n_classes, n_classes))
    np.add.at(counts, (y_true, y_pred), 1)
    views = counts.sum(axis=1, keepdims=True)
    return np.divide(counts, views, out=np.zeros_like(counts), where=views > 0)


def my_pick_request(test_scene_num, object_name, centroid, box, place):
    def pose(p):
        return {"position": {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])},
                "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}
    return {"test_scene_num": int(test_scene_num), "arm_name": box.arm, "object_name": object_name,
            "pick_pose": pose(centroid), "place_pose": pose(place)}


def my_grasp_width_yaw(points):
    import numpy as np
    xy = points[:, :2] - points[:, :2].mean(axis=0)
    _, vectors = np.linalg.eigh(np.cov(xy.T))    # eigenvalues ascending: column 0 is the short axis
    short = vectors[:, 0]
    along = xy @ short
    return along.max() - along.min(), np.arctan2(short[1], short[0])


def my_novelty_threshold(held, held_labels, reference, ref_labels, quantile):
    import numpy as np
    from scipy.spatial.distance import cdist
    distances = cdist(held, reference, metric="cityblock")
    distances[held_labels[:, None] != ref_labels[None, :]] = np.inf   # only the view's own class
    return np.quantile(distances.min(axis=1), quantile)


def my_tilt_degrees(quaternion):
    import numpy as np
    x, y, z, w = quaternion
    cos_tilt = 1.0 - 2.0 * (x * x + y * y)     # R[2, 2] of the rotation: the object's z axis against the world's
    return float(np.degrees(np.arccos(np.clip(cos_tilt, -1.0, 1.0))))


def my_sdf_pose(pose):
    import numpy as np
    x, y, z, roll, pitch, yaw = pose
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    T = np.eye(4)
    T[:3, :3] = Rz @ Ry @ Rx          # roll about x, then pitch about y, then yaw about z, all fixed axes
    T[:3, 3] = x, y, z
    return T


def my_colour_grid(points, colors, cells):
    import numpy as np
    lo, hi = points.min(axis=0), points.max(axis=0)
    unit = (points - (lo + hi) / 2) / max((hi - lo).max(), 1e-12) + 0.5
    index = np.clip(np.floor(unit * cells).astype(int), 0, cells - 1)
    flat = np.ravel_multi_index(index.T, (cells, cells, cells))
    counts = np.bincount(flat, minlength=cells ** 3)
    sums = np.stack([np.bincount(flat, weights=colors[:, c], minlength=cells ** 3) for c in range(3)])
    means = np.divide(sums, counts, out=np.zeros_like(sums), where=counts > 0)   # empty cells stay 0
    return means.reshape(3, cells, cells, cells)


SOLUTIONS = {
    "depth_to_points": my_depth_to_points,
    "radius_outlier": my_radius_outlier,
    "fit_plane_ransac": my_fit_plane,
    "euclidean_clusters": my_cluster_labels,
    "normal_histogram": my_normal_histogram,
    "confusion_matrix": my_confusion_matrix,
    "pick_request": my_pick_request,
    "object_box": my_grasp_width_yaw,
    "novelty_threshold": my_novelty_threshold,
    "tilt": my_tilt_degrees,
    "sdf_pose": my_sdf_pose,
    "colour_grid": my_colour_grid,
}


def reference_functions(key: str) -> tuple:
    """The reference solution objects a grader refuses for exercise `key`."""
    return (SOLUTIONS[key],) if key in SOLUTIONS else ()


def solution_source(function_name: str) -> str:
    """The source of the solution named `function_name` (as in the notebook)."""
    fn = next(f for f in SOLUTIONS.values() if f.__name__ == function_name)
    return inspect.getsource(fn)


def load(function_name: str):
    """A fresh function from the solution's source, as a notebook cell defines
    it (not the object in this module, which the graders refuse)."""
    namespace: dict = {}
    exec(compile(solution_source(function_name), f"<solution {function_name}>", "exec"), namespace)
    return namespace[function_name]
