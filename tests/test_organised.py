"""Organised clouds: the image-grid outlier filter and clustering on
synthetic camera clouds with known answers, and the voxel grid against Open3D's."""
from dataclasses import replace

import numpy as np
import open3d as o3d
import pytest

from workbook.geometry import Cloud
from workbook.perception import (filter_sizes, grid_clusters, statistical_outlier, voxel_grid, ImageNeighbours,
    grid_normals, grid_outlier, is_organised, FeatureConfig, GridNormals, PerceptionParams, perceive)
from workbook.base import WorkbookError

H, W, F = 60, 80, 500.0  # image rows, columns, focal length in pixels (2 mm a pixel at 1 m)


def camera_cloud(depth: np.ndarray, labels=None) -> Cloud:
    """Back-project an (H, W) depth image (metres, camera at the origin looking
    along +z) into an organised cloud; NaN depth means no point."""
    v, u = np.mgrid[0:H, 0:W]
    rays = np.stack([(u - W / 2) / F, (v - H / 2) / F, np.ones_like(u, dtype=float)], axis=-1)
    points = (rays * depth[..., None]).reshape(-1, 3)
    keep = np.flatnonzero(np.isfinite(depth).ravel())
    lab = np.zeros(H * W, np.int32) if labels is None else np.asarray(labels).ravel()
    return Cloud(points[keep], np.full((len(keep), 3), 0.5), lab[keep], keep, ["a", "b"], (H, W),
                 viewpoint=np.zeros(3))


def tilted_plane(rng=None) -> np.ndarray:
    """Depth of the plane z = 1 + 0.3 x (x in metres), with 0.3 mm noise."""
    v, u = np.mgrid[0:H, 0:W]
    x_over_z = (u - W / 2) / F
    depth = 1.0 / (1.0 - 0.3 * x_over_z)
    if rng is not None:
        depth = depth + rng.normal(0.0, 0.0003, depth.shape)
    return depth


def test_a_camera_cloud_is_organised_and_a_voxel_grid_is_not():
    cloud = camera_cloud(tilted_plane())
    assert is_organised(cloud) and is_organised(cloud.select(np.arange(0, len(cloud), 3)))
    assert not is_organised(voxel_grid(cloud, 0.01))
    with pytest.raises(WorkbookError, match="organised"):
        grid_outlier(voxel_grid(cloud, 0.01), 1.0)


def test_grid_outlier_removes_speckle_and_keeps_the_surface(rng=np.random.default_rng(0)):
    depth = tilted_plane(rng)
    speckle = rng.random(depth.shape) < 0.02
    depth[speckle] += rng.choice([-1, 1], speckle.sum()) * rng.uniform(0.05, 0.3, speckle.sum())
    cloud = camera_cloud(depth, np.where(speckle, 1, 0))
    kept = grid_outlier(cloud, 1.0)
    assert np.sum(kept.labels == 1) <= 0.05 * speckle.sum()          # the speckle is gone
    assert np.sum(kept.labels == 0) >= 0.98 * np.sum(~speckle)        # the surface stays


def test_grid_normals_of_a_tilted_plane_face_the_camera(rng=np.random.default_rng(1)):
    plane = np.array([-0.3, 0.0, 1.0]) / np.linalg.norm([-0.3, 0.0, 1.0])   # z - 0.3 x = 1
    clean = grid_normals(camera_cloud(tilted_plane()), step=2, radius=0.02)
    np.testing.assert_allclose(clean, np.tile(-plane, (len(clean), 1)), atol=1e-9)   # facing the camera at the origin
    noisy = grid_normals(camera_cloud(tilted_plane(rng)), step=2, radius=0.02)
    angles = np.degrees(np.arccos(np.clip(noisy @ -plane, -1, 1)))            # 0.3 mm of noise on 2 mm pixels
    assert np.median(angles) < 5 and np.percentile(angles, 95) < 15
    np.testing.assert_allclose(np.linalg.norm(noisy, axis=1), 1.0)
    edge = camera_cloud(np.where(np.arange(W) < W // 2, 1.0, 1.3)[None, :].repeat(H, axis=0))
    n = grid_normals(edge, step=2, radius=0.02)                             # a depth step is no tangent
    assert np.all(n[:, 2] < -0.99)                                          # both fronto-parallel halves face -z


def test_grid_clusters_split_at_a_depth_step_and_join_across_it_with_a_large_tolerance():
    depth = np.ones((H, W))
    depth[:, W // 2:] = 1.3                       # right half 30 cm farther: two surfaces
    cloud = camera_cloud(depth)
    labels = grid_clusters(cloud, 0.02)
    near = cloud.points[:, 2] < 1.1
    assert len(np.unique(labels)) == 2 and len(np.unique(labels[near])) == 1
    assert len(np.unique(grid_clusters(cloud, 0.5))) == 1
    depth[:, W // 4] = np.nan                     # a column with no points cuts the near surface in two
    assert len(np.unique(grid_clusters(camera_cloud(depth), 0.02))) == 3


def two_surfaces(rng) -> Cloud:
    """A camera cloud of a tilted plane with a 30 cm depth step (two clusters),
    2% speckle thrown 20 cm towards the camera and 5% pixels with no return."""
    depth = tilted_plane(rng)
    depth[:, W // 2:] += 0.3
    depth[rng.random(depth.shape) < 0.02] -= 0.2
    depth[rng.random(depth.shape) < 0.05] = np.nan
    return camera_cloud(depth)


def test_neighbours_with_points_dropped_give_what_the_cloud_of_the_others_gives(rng=np.random.default_rng(4)):
    cloud = two_surfaces(rng)
    # Points dropped at random, among the surfaces: their neighbours must really be forgotten.
    keep = rng.random(len(cloud)) < 0.8
    kept = cloud.select(keep)
    neighbours = ImageNeighbours(cloud, 2).drop(keep)
    shared, alone = grid_clusters(cloud, 0.02, neighbours)[keep], grid_clusters(kept, 0.02)
    assert len(np.unique(alone)) >= 2
    # the same partition of the kept points (the ids differ: dropped points are components of their own)
    pairs = np.unique(np.stack([shared, alone]), axis=1)
    assert pairs.shape[1] == len(np.unique(shared)) == len(np.unique(alone))
    np.testing.assert_array_equal(grid_normals(cloud, 2, 0.02, neighbours), grid_normals(kept, 2, 0.02))
    assert not np.array_equal(grid_normals(cloud, 2, 0.02)[keep], grid_normals(kept, 2, 0.02))  # dropping matters
    # dropping twice is dropping both
    second = rng.random(len(cloud)) < 0.9
    twice = ImageNeighbours(cloud, 2).drop(keep).drop(second)
    both = cloud.select(keep & second)
    np.testing.assert_array_equal(grid_normals(cloud, 2, 0.02, twice), grid_normals(both, 2, 0.02))


def test_image_neighbours_refuse_what_they_cannot_answer(rng=np.random.default_rng(6)):
    cloud = two_surfaces(rng)
    neighbours = ImageNeighbours(cloud, 2)
    with pytest.raises(WorkbookError, match="look 2 pixels away, not 3"):
        grid_normals(cloud, 3, 0.02, neighbours)
    other = cloud.select(np.arange(0, len(cloud), 2))
    with pytest.raises(WorkbookError, match="another cloud"):
        grid_clusters(other, 0.02, neighbours)
    with pytest.raises(WorkbookError, match="another cloud"):
        grid_normals(other, 2, 0.02, neighbours)
    with pytest.raises(WorkbookError, match="boolean mask"):
        neighbours.drop(np.ones(len(cloud) - 1, dtype=bool))
    with pytest.raises(WorkbookError, match="boolean mask"):
        neighbours.drop(np.arange(len(cloud)))
    with pytest.raises(WorkbookError, match="indices of the cloud"):
        grid_normals(cloud, 2, 0.02, neighbours, which=np.array([0, -1]))
    assert neighbours.grid.points_at(np.array([cloud.pixels[5], H * W + 7, -3])).tolist() == [5, -1, -1]


@pytest.mark.parametrize("outlier_method, order", [
    ("pixels", ("pass_through", "outlier", "voxel")),      # the outlier filter's neighbours, carried to the voxel grid
    ("kdtree", ("pass_through", "outlier", "voxel")),    # neighbours found again at the voxel grid
    ("pixels", ("pass_through", "voxel")),                 # no outlier filter
])
def test_perception_s_normals_are_those_of_each_voxel_s_first_raw_point(outlier_method, order,
                                                                          rng=np.random.default_rng(5)):
    cloud = two_surfaces(rng)
    params = PerceptionParams(pass_x=(-10, 10), pass_y=(-10, 10), pass_z=(-10, 10), leaf=0.006,
                              outlier_method=outlier_method, cluster_min_size=5)
    result = perceive(cloud, params, GridNormals(), order)
    # step by step: every raw point's normal, then the voxel grid keeps each cube's first point's
    fine = cloud if "outlier" not in order else (
        grid_outlier(cloud, params.outlier_std) if outlier_method == "pixels"
        else statistical_outlier(cloud, params.outlier_k, params.outlier_std))   # the box crops nothing here
    down, _ = voxel_grid(replace(fine, normals=grid_normals(fine, 2, 0.02)), params.leaf,
                         grid_clusters(fine, params.cluster_tolerance))
    assert result.objects.normals is not None and len(result.objects) == len(down) < len(fine)
    np.testing.assert_array_equal(result.objects.pixels, down.pixels)
    np.testing.assert_array_equal(result.objects.normals, down.normals)


def test_normals_that_look_farther_than_the_pipeline_s_grid_get_a_wider_grid(rng=np.random.default_rng(8)):
    """The outlier filter lays the image grid out with room for 2 pixels; a
    normal_step of 3 needs a wider one, with the same dropped points."""
    cloud = two_surfaces(rng)
    params = PerceptionParams(pass_x=(-10, 10), pass_y=(-10, 10), pass_z=(-10, 10), leaf=0.006, cluster_min_size=5)
    result = perceive(cloud, params, GridNormals(FeatureConfig(normal_step=3)), ("pass_through", "outlier", "voxel"))
    fine = grid_outlier(cloud, params.outlier_std)
    down, _ = voxel_grid(replace(fine, normals=grid_normals(fine, 3, 0.02)), params.leaf,
                         grid_clusters(fine, params.cluster_tolerance))
    np.testing.assert_array_equal(result.objects.normals, down.normals)
    assert not np.array_equal(result.objects.normals, voxel_grid(replace(fine, normals=grid_normals(fine, 2, 0.02)),
                                                                 params.leaf, grid_clusters(fine, 0.0125))[0].normals)
    neighbours = ImageNeighbours(cloud, 2).drop(fine_mask := np.isin(cloud.pixels, fine.pixels))
    wider = neighbours.reaching(3)
    assert wider is not neighbours and wider.grid.pad == 3 and neighbours.reaching(2) is neighbours
    np.testing.assert_array_equal(grid_normals(cloud, 3, 0.02, wider), grid_normals(cloud.select(fine_mask), 3, 0.02))


def test_perception_without_a_voxel_grid_gets_the_normals_and_clusters_of_the_filtered_cloud(
        rng=np.random.default_rng(7)):
    cloud = two_surfaces(rng)
    params = PerceptionParams(pass_x=(-10, 10), pass_y=(-10, 10), pass_z=(-10, 10), cluster_min_size=5,
                              cluster_max_size=100000)
    result = perceive(cloud, params, GridNormals(), ("pass_through", "outlier"))
    fine = grid_outlier(cloud, params.outlier_std)
    np.testing.assert_array_equal(result.objects.points, fine.points)
    np.testing.assert_array_equal(result.objects.normals, grid_normals(fine, 2, 0.02))
    np.testing.assert_array_equal(result.labels, filter_sizes(grid_clusters(fine, params.cluster_tolerance), 5, 100000))


def test_the_voxel_grid_keeps_each_cube_s_first_normal_label_and_pixel():
    points = np.array([[0.001, 0.001, 0.001], [0.002, 0.002, 0.002], [0.05, 0.05, 0.05], [0.003, 0.003, 0.003]])
    normals = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [0, -1.0, 0]])
    cloud = Cloud(points, np.zeros((4, 3)), labels=[0, 1, 1, 0], pixels=[10, 11, 12, 13], normals=normals)
    down = voxel_grid(cloud, 0.01)
    order = np.argsort(down.pixels)
    np.testing.assert_array_equal(down.pixels[order], [10, 12])
    np.testing.assert_array_equal(down.normals[order], [[1.0, 0, 0], [0, 0, 1.0]])
    np.testing.assert_array_equal(down.labels[order], [0, 1])
    grouped, groups = voxel_grid(cloud, 0.01, np.array([0, 1, 0, 1]))    # 0 shares a cube with 1 and 3, not a group
    order = np.argsort(grouped.pixels)
    np.testing.assert_array_equal(grouped.pixels[order], [10, 11, 12])
    np.testing.assert_array_equal(grouped.normals[order], [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])


def test_the_voxel_grid_gives_open3d_s_points(rng=np.random.default_rng(2)):
    points = rng.uniform(0.0, 0.2, (3000, 3))
    cloud = Cloud(points, rng.random((3000, 3)))
    ours = voxel_grid(cloud, 0.013)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    pcd.colors = o3d.utility.Vector3dVector(cloud.colors)
    theirs = pcd.voxel_down_sample(0.013)
    order = np.lexsort(ours.points.T)
    other = np.lexsort(np.asarray(theirs.points).T)
    np.testing.assert_allclose(ours.points[order], np.asarray(theirs.points)[other], atol=1e-12)
    np.testing.assert_allclose(ours.colors[order], np.asarray(theirs.colors)[other], atol=1e-12)
    assert ours.weights.sum() == 3000


def test_voxel_groups_never_share_a_cube():
    points = np.array([[0.001, 0.001, 0.001], [0.002, 0.002, 0.002], [0.003, 0.003, 0.003]])
    cloud = Cloud(points, np.zeros((3, 3)))
    assert len(voxel_grid(cloud, 0.01)) == 1
    down, groups = voxel_grid(cloud, 0.01, np.array([4, 7, 4]))
    assert len(down) == 2 and sorted(groups.tolist()) == [4, 7]
    np.testing.assert_allclose(down.points[groups == 4][0], [0.002, 0.002, 0.002])


def test_the_grid_methods_fall_back_to_the_k_d_tree_on_a_cloud_that_is_not_organised():
    depth = np.ones((H, W))
    depth[:, W // 2:] = 1.3
    cloud = camera_cloud(depth)
    flat = Cloud(cloud.points, cloud.colors)          # the same points, read from a file: no pixels
    box = dict(pass_x=(-10, 10), pass_y=(-10, 10), pass_z=(-10, 10), leaf=0.005, cluster_min_size=5)
    order = ("pass_through", "outlier", "voxel")
    grid, tree = (perceive(c, PerceptionParams(**box), GridNormals(), order) for c in (cloud, flat))
    assert [s.name for s in grid.stages if s.name != "normals"] == [s.name for s in tree.stages]
    assert grid.clusters[0].normals is not None and tree.clusters[0].normals is None   # no grid, no grid normals
    assert len(grid.clusters) == len(tree.clusters) == 2
    by_tree = perceive(flat, PerceptionParams(**box, outlier_method="kdtree", cluster_method="euclidean"),
                       order=order)
    np.testing.assert_array_equal(tree.centroids, by_tree.centroids)


def test_an_organised_cloud_without_a_viewpoint_is_perceived_without_grid_normals():
    depth = np.ones((H, W))
    depth[:, W // 2:] = 1.3
    cloud = camera_cloud(depth)
    cloud.viewpoint = None
    box = dict(pass_x=(-10, 10), pass_y=(-10, 10), pass_z=(-10, 10), leaf=0.005, cluster_min_size=5)
    result = perceive(cloud, PerceptionParams(**box), GridNormals(), ("pass_through", "outlier", "voxel"))
    assert len(result.clusters) == 2 and result.clusters[0].normals is None
    assert "normals" not in [s.name for s in result.stages]


def test_the_voxel_grid_refuses_nan_points_and_keeps_its_shape_when_empty():
    empty = Cloud(np.zeros((0, 3)), np.zeros((0, 3)))
    down, groups = voxel_grid(empty, 0.01, np.zeros(0, dtype=np.int64))
    assert len(down) == 0 and len(groups) == 0
    with pytest.raises(WorkbookError, match="NaN"):
        voxel_grid(Cloud(np.array([[0.0, 0.0, np.nan], [0.1, 0.1, 0.1]]), np.zeros((2, 3))), 0.01)


def test_each_direction_s_pairs_come_together_before_and_after_dropping(rng=np.random.default_rng(9)):
    cloud = two_surfaces(rng)
    keep = rng.random(len(cloud)) < 0.7
    for neighbours in (ImageNeighbours(cloud), ImageNeighbours(cloud).drop(keep),
                       ImageNeighbours(cloud).drop(keep).drop(rng.random(len(cloud)) < 0.9),
                       ImageNeighbours(cloud).drop(keep).reaching(3),
                       ImageNeighbours(cloud).drop(np.zeros(len(cloud), bool))):
        i, j, _ = neighbours.pairs
        lines = neighbours.lines
        assert lines[0].start == 0 and lines[-1].stop == len(i)
        grid = neighbours.grid
        for (drow, dcol), line in zip(((0, 1), (1, 0)), lines):   # organised.RING
            np.testing.assert_array_equal(grid.index[grid.at[i[line]] + grid.offset(drow, dcol)], j[line])


def test_the_old_outlier_name_grid_still_works_for_a_release_and_says_its_new_name():
    with pytest.warns(FutureWarning, match="'pixels'"):
        params = PerceptionParams(outlier_method="grid")
    assert params.outlier_method == "pixels"
    with pytest.raises(WorkbookError, match="expected pixels or kdtree"):
        PerceptionParams(outlier_method="image").validate()


def test_each_pair_s_steps_are_its_points_difference_and_its_distance_their_length(rng=np.random.default_rng(10)):
    cloud = two_surfaces(rng)
    keep = rng.random(len(cloud)) < 0.7
    for neighbours in (ImageNeighbours(cloud), ImageNeighbours(cloud).drop(keep), ImageNeighbours(cloud).drop(keep).reaching(3)):
        i, j, d = neighbours.pairs
        steps = neighbours.steps
        assert steps.shape == (3, len(i)) and all(row.flags.c_contiguous for row in steps)
        np.testing.assert_array_equal(steps, (cloud.points[j] - cloud.points[i]).T)   # the same bits
        np.testing.assert_array_equal(d, np.sqrt(steps[0] * steps[0] + steps[1] * steps[1] + steps[2] * steps[2]))
