"""Perception stages on synthetic clouds with known answers, then the whole
pipeline on the three test worlds."""

import numpy as np
import pytest

from workbook.geometry import Cloud
from workbook.perception import (centroids, dbscan_clusters, euclidean_clusters, crop, pass_through,
    statistical_outlier, voxel_grid, GridNormals, PerceptionParams, match_clusters, perceive, fit_plane_ransac,
    point_plane_distance, ransac_plane, WRITEUP_ORDER, perceive_writeup)
from workbook.base import WorkbookError


def cloud_of(points, labels=None):
    points = np.asarray(points, dtype=float)
    return Cloud(points, np.full_like(points, 0.5), labels)


def lattice(n=10, step=0.01):
    g = np.arange(n) * step
    return np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)


def plane_with_outliers(rng, n=3000, n_out=300, z=0.6):
    xy = rng.uniform(-0.5, 0.5, (n, 2))
    plane = np.column_stack([xy, z + rng.normal(0, 0.002, n)])
    outliers = rng.uniform([-0.5, -0.5, z + 0.05], [0.5, 0.5, z + 0.5], (n_out, 3))
    return plane, outliers


def blobs(rng, centres=((0, 0, 0), (0.3, 0, 0)), n=400, sd=0.01):
    return np.concatenate([rng.normal(c, sd, (n, 3)) for c in centres])


# --- filters -----------------------------------------------------------------------------

def test_voxel_grid_on_a_lattice_keeps_one_point_per_cube():
    points = lattice(10, 0.01) + 0.0001  # 1000 points, 1 cm apart
    same = voxel_grid(cloud_of(points), 0.01)  # one lattice point per 1 cm cube
    assert len(same) == 1000 and set(same.weights) == {1.0}
    # Open3D's cubes start half a leaf below the minimum: with 2 cm cubes the
    # 10 lattice columns fall 1, 2, 2, 2, 2, 1 per cube, 6 cubes per axis.
    down = voxel_grid(cloud_of(points), 0.02)
    assert len(down) == 6 ** 3
    assert down.weights.sum() == 1000 and set(down.weights) == {1.0, 2.0, 4.0, 8.0}
    np.testing.assert_allclose(down.centroid(), points.mean(axis=0), atol=1e-9)
    np.testing.assert_allclose(np.unique(np.round(down.points[:, 0], 6)),
                               [0.0001, 0.0151, 0.0351, 0.0551, 0.0751, 0.0901])


def test_voxel_grid_keeps_labels_of_its_points():
    points = np.array([[0, 0, 0], [0.001, 0, 0], [0.1, 0, 0], [0.101, 0, 0]])
    down = voxel_grid(cloud_of(points, [3, 3, 5, 5]), 0.01)
    assert sorted(down.labels.tolist()) == [3, 5]


def test_pass_through_keeps_the_range_on_one_axis():
    points = np.array([[0, 0, 0.5], [0, 0, 0.7], [0, 0, 1.2], [0, 0, 0.6]])
    kept = pass_through(cloud_of(points), "z", 0.6, 1.0)
    assert sorted(kept.points[:, 2].tolist()) == [0.6, 0.7]
    box = crop(cloud_of(lattice(10, 0.01)), ((0.0, 0.045), (0.0, 1.0), (0.02, 0.05)))
    assert len(box) == 5 * 10 * 4


def test_statistical_outlier_removes_isolated_points(rng=np.random.default_rng(1)):
    plane, outliers = plane_with_outliers(rng)
    cloud = cloud_of(np.concatenate([plane, outliers]), [0] * len(plane) + [1] * len(outliers))
    kept = statistical_outlier(cloud, 8, 1.0)
    assert np.mean(kept.labels == 1) < 0.02       # almost all outliers gone
    assert (kept.labels == 0).sum() > 0.9 * len(plane)  # the plane stays


# --- RANSAC ------------------------------------------------------------------------------

def test_ransac_finds_the_plane_among_outliers():
    plane, outliers = plane_with_outliers(np.random.default_rng(2))
    cloud = cloud_of(np.concatenate([plane, outliers]), [0] * len(plane) + [1] * len(outliers))
    found = ransac_plane(cloud, 0.01)
    a, b, c, d = found.model
    assert np.degrees(np.arccos(c)) < 1.0          # horizontal, normal up
    assert -d / c == pytest.approx(0.6, abs=0.002)  # at z = 0.6
    assert np.mean(found.inliers.labels == 0) > 0.99 and (found.inliers.labels == 0).sum() > 0.99 * len(plane)
    assert np.all(found.outliers.labels[found.outliers.points[:, 2] > 0.62] == 1)


def test_ransac_is_deterministic_for_a_seed():
    plane, outliers = plane_with_outliers(np.random.default_rng(8))
    cloud = cloud_of(np.concatenate([plane, outliers]))
    a, b = ransac_plane(cloud, 0.01, seed=5), ransac_plane(cloud, 0.01, seed=5)
    np.testing.assert_array_equal(a.model, b.model)
    np.testing.assert_array_equal(a.mask, b.mask)


@pytest.mark.parametrize("ours", ["loop", "vectorised"])
def test_our_ransac_agrees_with_open3d(ours):
    from workbook.perception import open3d_plane
    plane, outliers = plane_with_outliers(np.random.default_rng(3))
    points = np.concatenate([plane, outliers])
    if ours == "loop":
        model, mask = fit_plane_ransac(points, 0.01, seed=0)
    else:
        found = ransac_plane(cloud_of(points), 0.01)
        model, mask = found.model, found.mask
    o3d_model, _ = open3d_plane(cloud_of(points), 0.01)
    assert np.dot(model[:3], o3d_model[:3]) > np.cos(np.radians(1))
    assert model[3] == pytest.approx(o3d_model[3], abs=0.003)
    assert mask[:len(plane)].mean() > 0.99 and mask[len(plane):].mean() < 0.05
    np.testing.assert_array_less(point_plane_distance(points[mask], model), 0.01)


def test_a_cloud_with_no_plane_is_an_error_naming_the_parameter():
    points = np.random.default_rng(4).uniform(0, 1, (2000, 3))
    with pytest.raises(WorkbookError, match="ransac_distance.*no plane found"):
        ransac_plane(cloud_of(points), 0.002, min_inliers=0.05)


def test_all_finite_sees_nan_and_infinity_but_not_an_overflowing_sum():
    from workbook.geometry import all_finite
    assert all_finite(np.ones((4, 3))) and all_finite(np.full((4, 3), 1e308))
    assert not all_finite(np.array([[0.0, np.nan, 1.0]])) and not all_finite(np.array([[np.inf, 0.0, 0.0]]))


@pytest.mark.parametrize("points", [
    np.column_stack([np.linspace(0, 1, 200), np.linspace(0, 2, 200), np.linspace(0, 3, 200)]),   # a line
    np.tile([0.4, 0.1, 0.7], (200, 1)),                                                            # one point
])
def test_ransac_on_points_that_make_no_plane_says_so(points):
    with pytest.raises(WorkbookError, match="no plane found"):
        ransac_plane(cloud_of(points), 0.01)


# --- clustering ---------------------------------------------------------------------------

@pytest.mark.parametrize("method", ["euclidean", "dbscan"])
def test_two_separated_blobs_make_two_clusters(method):
    points = blobs(np.random.default_rng(5), n=400)
    labels = euclidean_clusters(points, 0.02, 10, 1000) if method == "euclidean" else dbscan_clusters(points, 0.02, 5)
    assert sorted(set(labels.tolist()) - {-1}) == [0, 1]
    first, second = labels[:400], labels[400:]
    assert len(set(first) - {-1}) == 1 and len(set(second) - {-1}) == 1 and first[0] != second[-1]
    assert np.mean(labels >= 0) > 0.97


def test_euclidean_cluster_sizes_are_enforced_and_ordered_largest_first():
    rng = np.random.default_rng(6)
    points = np.concatenate([rng.normal((0, 0, 0), 0.005, (300, 3)), rng.normal((1, 0, 0), 0.005, (100, 3)),
                             rng.normal((2, 0, 0), 0.005, (5, 3))])
    labels = euclidean_clusters(points, 0.02, min_size=10, max_size=200)
    assert set(labels[:300]) == {-1}  # too big
    assert set(labels[300:400]) == {0}
    assert set(labels[400:]) == {-1}  # too small
    labels = euclidean_clusters(points, 0.02, min_size=10, max_size=1000)
    assert set(labels[:300]) == {0} and set(labels[300:400]) == {1}


def test_centroids_are_weighted_means():
    points = np.array([[0, 0, 0], [1, 0, 0], [5, 5, 5]], dtype=float)
    np.testing.assert_allclose(centroids(points, np.array([0, 0, -1]), np.array([1.0, 3.0, 1.0])),
                               [[0.75, 0, 0]])


@pytest.mark.parametrize("call, field", [
    (lambda: euclidean_clusters(np.zeros((5, 3)), 0.01, 10, 5), "cluster_min_size"),
    (lambda: euclidean_clusters(np.zeros((5, 3)), -0.01), "cluster_tolerance"),
    (lambda: voxel_grid(cloud_of(np.zeros((5, 3))), -0.005), "leaf"),
    (lambda: PerceptionParams(leaf=-0.005).validate(), "leaf"),
    (lambda: PerceptionParams(cluster_min_size=500, cluster_max_size=100).validate(), "cluster_min_size"),
    (lambda: PerceptionParams(pass_z=(1.0, 0.6)).validate(), "pass_z"),
    (lambda: statistical_outlier(cloud_of(np.zeros((5, 3))), 0, 1.0), "outlier_k"),
    (lambda: perceive(cloud_of(np.zeros((0, 3)))), "cloud"),
    (lambda: perceive(cloud_of(np.full((100, 3), np.nan))), "cloud"),
])
def test_bad_input_names_the_parameter(call, field):
    with pytest.raises(WorkbookError) as exc:
        call()
    assert exc.value.field == field and field in str(exc.value)


# --- the pipeline on the test worlds ------------------------------------------------------

@pytest.fixture(scope="module")
def world_clouds():
    from workbook.sim import Camera, frame_to_cloud, build_scene
    clouds = {}
    for world in (1, 2, 3):
        with build_scene(world) as scene:
            clouds[world] = frame_to_cloud(Camera.from_scene(scene).render(seed=0))
    return clouds


@pytest.mark.parametrize("method", ["segment", "grid", "euclidean", "dbscan"])
@pytest.mark.parametrize("world, expected", [(1, 3), (2, 5), (3, 8)])
def test_each_world_gives_one_clean_cluster_per_object(world_clouds, world, expected, method):
    cloud = world_clouds[world]
    result = perceive(cloud, PerceptionParams(cluster_method=method))
    matches = match_clusters(result, cloud)
    assert len(matches) == expected
    assert len({m.object for m in matches}) == expected          # each a distinct object
    assert min(m.purity for m in matches) > 0.99                  # the README: purity over 99%
    assert sum(m.table_fraction * m.points for m in matches) == 0  # no table points
    # the README: centroids within 6 mm of the centre of each object's visible points, and with the default
    # method 5.5 mm at most (given to a tenth of a millimetre: below 5.55 mm), world 3's sticky notes
    worst = max(matches, key=lambda m: m.centroid_error)
    assert worst.centroid_error <= 0.006
    if method == PerceptionParams().cluster_method:
        assert worst.centroid_error < 0.00555, worst
        if world == 3:
            assert worst.object == "sticky_notes", worst


def test_the_writeup_order_finds_the_same_clusters(world_clouds):
    cloud = world_clouds[3]
    ours = perceive(cloud)
    theirs = perceive_writeup(cloud)
    assert sorted(m.object for m in match_clusters(ours, cloud)) == sorted(m.object for m in match_clusters(theirs, cloud))
    assert [s.name for s in theirs.stages[1:5]] == list(WRITEUP_ORDER)


def test_the_pipeline_is_deterministic(world_clouds):
    a, b = perceive(world_clouds[2]), perceive(world_clouds[2])
    np.testing.assert_array_equal(a.centroids, b.centroids)
    assert [len(c) for c in a.clusters] == [len(c) for c in b.clusters]


def test_stages_record_point_counts_and_times(world_clouds, monkeypatch):
    """The stages' times split perceive's time between them, none left out and
    none counted twice: on a clock that moves 1 ms at every reading, they add
    up to the clock's whole advance, in whole milliseconds."""
    import types
    from workbook.perception import _pipeline as perception
    readings = []

    def clock():
        readings.append(len(readings) * 0.001)
        return readings[-1]
    monkeypatch.setattr(perception, "time", types.SimpleNamespace(perf_counter=clock))
    result = perceive(world_clouds[3], normals=GridNormals())
    names = [s.name for s in result.stages]
    assert names == ["input", "pass_through", "ransac", "outlier", "voxel", "normals", "cluster"]
    counts = [s.points for s in result.stages]
    assert counts == sorted(counts, reverse=True)  # every stage shrinks the cloud
    ms = [s.ms for s in result.stages]
    assert all(m >= 1 and m == pytest.approx(round(m)) for m in ms), ms
    assert result.total_ms == pytest.approx(1000 * (readings[-1] - readings[0]))


def test_nothing_on_the_table_is_an_empty_result_with_a_warning(tmp_path):
    from workbook.sim import Camera, frame_to_cloud, build_scene
    world = tmp_path / "empty.yaml"
    world.write_text("name: empty\ntest_scene_num: 0\nobjects: []\n")
    with build_scene(world) as scene:
        cloud = frame_to_cloud(Camera.from_scene(scene).render(seed=0))
    with pytest.warns(UserWarning, match="nothing found on the table"):
        result = perceive(cloud)
    assert result.clusters == [] and result.centroids.shape == (0, 3)


def test_perceive_on_a_cloud_with_no_plane_names_the_parameter():
    rng = np.random.default_rng(7)
    points = rng.uniform([0.3, -0.5, 0.6], [1.0, 0.5, 1.1], (20000, 3))  # a box full of points, no surface
    with pytest.raises(WorkbookError) as exc:
        perceive(cloud_of(points))
    assert exc.value.field == "ransac_distance" and "no plane found" in str(exc.value)


def test_perceive_tables_returns_one_perception_result_of_new_clusters():
    """A fused map, table by table: the same result type as perceive, each
    cluster a new cloud with the viewpoint of the camera that faced it, and
    the table's own result (per_table) left as perceived."""
    from types import SimpleNamespace

    from workbook.perception import PerceptionResult
    from workbook.recognition import perceive_tables
    rng = np.random.default_rng(11)
    table = SimpleNamespace(yaw=0.0, size=(0.6, 0.6), centre=(0.7, 0.0), height=0.7, contains_xy=lambda xy: True)
    world = SimpleNamespace(tables={"main": table}, boxes=[])
    top = np.column_stack([rng.uniform(0.45, 0.95, 6000), rng.uniform(-0.25, 0.25, 6000), np.full(6000, 0.7)])
    box = rng.uniform([0.65, -0.05, 0.72], [0.75, 0.05, 0.82], (3000, 3))
    cloud = cloud_of(np.concatenate([top, box]), [-1] * 6000 + [0] * 3000)
    ahead = SimpleNamespace(camera_position=np.array([0.0, 0.0, 1.5]), forward=np.array([0.7071, 0.0, -0.7071]))
    aside = SimpleNamespace(camera_position=np.array([0.7, 1.0, 1.5]), forward=np.array([0.0, 1.0, 0.0]))
    found = perceive_tables(cloud, world, [aside, ahead])
    assert isinstance(found, PerceptionResult) and found.tables == ["main"] and len(found.clusters) == 1
    own = found.per_table["main"]
    assert isinstance(own, PerceptionResult) and own.clusters[0] is not found.clusters[0]
    np.testing.assert_array_equal(found.clusters[0].viewpoint, ahead.camera_position)
    assert own.clusters[0].viewpoint is None and cloud.viewpoint is None          # nothing changed in place
    np.testing.assert_array_equal(found.clusters[0].points, own.clusters[0].points)
    np.testing.assert_array_equal(found.centroids, own.centroids)
    assert np.all(found.clusters[0].labels == 0) and found.total_ms == own.total_ms
