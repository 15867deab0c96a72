"""Features on clusters with known answers, and on the test worlds."""
from dataclasses import replace

import numpy as np
import pytest

from workbook.geometry import Cloud
from workbook.base import WorkbookError
from workbook.perception import (FeatureConfig, GridNormals, channel_histograms, cluster_features, colour_histogram,
    estimate_normals, extents, features_of, normal_histogram, rgb_to_hsv)


def test_channel_histograms_count_each_column_and_sum_to_one():
    values = np.array([[0.0, 0.5, 1.0], [0.1, 0.6, 0.99], [0.9, 0.5, 0.0]])
    h = channel_histograms(values, 4, (0.0, 1.0))
    np.testing.assert_allclose(h.reshape(3, 4), [[2, 0, 0, 1], [0, 0, 3, 0], [1, 0, 0, 2]] / np.array(3.0))
    assert h.reshape(3, 4).sum(axis=1) == pytest.approx([1, 1, 1])


def test_colour_histogram_matches_numpy_histogram_in_hsv():
    from matplotlib.colors import rgb_to_hsv
    colors = np.random.default_rng(0).random((500, 3))
    hsv = rgb_to_hsv(colors)
    expected = np.concatenate([np.histogram(hsv[:, i], bins=8, range=(0, 1))[0] for i in range(3)]) / 500
    np.testing.assert_allclose(colour_histogram(colors, 8, "hsv"), expected)


def test_rgb_to_hsv_gives_matplotlibs_values_bit_for_bit():
    import matplotlib.colors
    rng = np.random.default_rng(3)
    colors = np.vstack([rng.random((2000, 3)),
                        rng.integers(0, 3, (500, 3)) / 2.0,      # ties between channels, greys, black, white
                        rng.integers(0, 256, (500, 3)) / 255.0,  # 8-bit colours, as the camera gives
                        [[0, 0, 0], [1, 1, 1], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [0, 1, 1], [1, 0, 1]]])
    ours, theirs = rgb_to_hsv(colors), matplotlib.colors.rgb_to_hsv(colors)
    assert ours.shape == theirs.shape == colors.shape
    np.testing.assert_array_equal(ours, theirs)
    assert rgb_to_hsv(np.zeros((0, 3))).shape == (0, 3)


def test_features_clip_huge_colours_and_refuse_nan_ones():
    rng = np.random.default_rng(8)
    points = rng.random((50, 3))
    huge = np.full((50, 3), 1e308)                    # finite, though their sum is not: clipped to white
    assert features_of([Cloud(points, huge)])[0][:96].sum() == pytest.approx(3.0)
    nan = rng.random((50, 3))
    nan[7, 1] = np.nan
    with pytest.raises(WorkbookError, match="colours contain NaN"):
        features_of([Cloud(points, nan)])


def test_hue_is_the_same_in_shade_and_in_light():
    red = np.tile([0.8, 0.1, 0.1], (100, 1))
    dim = red * 0.5
    h_bright, h_dim = colour_histogram(red, 16, "hsv"), colour_histogram(dim, 16, "hsv")
    np.testing.assert_array_equal(h_bright[:16], h_dim[:16])           # hue unchanged
    assert not np.array_equal(colour_histogram(red, 16, "rgb"), colour_histogram(dim, 16, "rgb"))


def test_normals_of_a_box_face_point_out_towards_the_camera():
    rng = np.random.default_rng(1)
    face = np.column_stack([np.zeros(400), rng.uniform(0, 0.1, 400), rng.uniform(0, 0.1, 400)])  # the plane x = 0
    normals = estimate_normals(face, 0.02, 30, viewpoint=(-1.0, 0.05, 0.05))
    np.testing.assert_allclose(normals, np.tile([-1.0, 0, 0], (400, 1)), atol=1e-6)
    h = normal_histogram(normals, 4)
    assert h[0] == pytest.approx(1.0)  # every x component in the lowest bin


def test_extents_of_a_box_longest_first():
    rng = np.random.default_rng(2)
    points = rng.uniform(0, 1, (3000, 3)) * [0.2, 0.05, 0.1]
    np.testing.assert_allclose(extents(points), [0.2, 0.1, 0.05], atol=0.005)
    flat = np.column_stack([rng.uniform(0, 1, (50, 2)), np.zeros(50)])
    assert extents(flat)[2] == 0.0


def test_feature_vector_has_the_configured_size_and_key(monkeypatch):
    config = FeatureConfig(colour_bins=8, normal_bins=5, extents=False)
    cloud = Cloud(np.random.default_rng(3).random((200, 3)) * 0.1, np.random.default_rng(4).random((200, 3)))
    f = cluster_features(cloud, config)
    assert f.shape == (config.size,) == (39,)
    # the key names the configuration: the same settings made apart give the same key, any one change another
    assert FeatureConfig(colour_bins=8, normal_bins=5, extents=False).key() == config.key()
    changes = dict(colour_space="rgb", colour_bins=9, colour_range=(0.0, 0.5), normal_bins=6, normal_range=(0.0, 1.0),
                   normal_method="pca", normal_step=3, normal_radius=0.03, normal_max_nn=20, normal_frame="world",
                   extents=True)
    assert set(changes) == set(config.as_dict()) - {"version"}
    keys = {replace(config, **{name: value}).key() for name, value in changes.items()}
    assert len(keys) == len(changes) and config.key() not in keys
    from workbook.perception import _features as features
    before = config.key()
    monkeypatch.setattr(features, "FEATURES_VERSION", features.FEATURES_VERSION + 1)   # new feature code
    assert config.key() != before


@pytest.mark.parametrize("cloud, field", [
    (Cloud(np.zeros((2, 3)), np.zeros((2, 3))), "cluster"),
    (Cloud(np.random.default_rng(0).random((10, 3)), np.full((10, 3), np.nan)), "colors"),
])
def test_bad_clusters_are_refused(cloud, field):
    with pytest.raises(WorkbookError) as exc:
        cluster_features(cloud)
    assert exc.value.field == field


def test_bad_config_is_refused():
    with pytest.raises(WorkbookError, match="colour_space"):
        FeatureConfig(colour_space="lab").validate()
    with pytest.raises(WorkbookError, match="normal_bins"):
        FeatureConfig(normal_bins=0).validate()


def test_world3_features_tell_the_shared_palettes_apart_only_with_shape(world3):
    """soap and soap2 share a palette: their colour histograms are closer to
    each other than to any other object's, and their extents differ."""
    from workbook.perception import match_clusters, perceive
    scene, frame, cloud = world3
    config = FeatureConfig()
    result = perceive(cloud, normals=GridNormals(config))
    names = [m.object for m in match_clusters(result, cloud)]
    F = dict(zip(names, features_of(result.clusters, config)))
    colour = {n: f[:3 * config.colour_bins] for n, f in F.items()}
    nearest = min((n for n in colour if n != "soap"), key=lambda n: np.abs(colour[n] - colour["soap"]).sum())
    assert nearest == "soap2"
    assert F["soap"][-3] > F["soap2"][-3] + 0.03  # the soap is the longer box


def test_features_of_many_clusters_at_once_equal_each_cluster_alone(rng=np.random.default_rng(7)):
    clusters = []
    for k in range(4):
        n = 50 + 40 * k
        points = rng.uniform(0, 1, (n, 3)) * [0.1, 0.06, 0.2] + [0.5 + 0.1 * k, 0.2 * k - 0.3, 0.7]
        normals = rng.normal(size=(n, 3))
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        clusters.append(Cloud(points, rng.random((n, 3)), viewpoint=np.array([0.0, 0.0, 1.4]), normals=normals))
    together = features_of(clusters)
    alone = np.stack([cluster_features(c) for c in clusters])
    np.testing.assert_allclose(together, alone, atol=1e-12)
    assert len({tuple(np.round(row, 9)) for row in together}) == 4          # and they do differ


def test_extents_follow_a_turned_box():
    rng = np.random.default_rng(8)
    box = rng.uniform(-0.5, 0.5, (4000, 3)) * [0.3, 0.12, 0.05]
    turn = np.array([[np.cos(0.7), -np.sin(0.7), 0], [np.sin(0.7), np.cos(0.7), 0], [0, 0, 1]])
    np.testing.assert_allclose(extents(box @ turn.T + [1.0, 2.0, 0.6]), [0.3, 0.12, 0.05], atol=0.005)


def test_grid_features_use_the_cluster_s_normals_and_pca_its_points():
    rng = np.random.default_rng(9)
    face = np.column_stack([np.zeros(300), rng.uniform(0, 0.1, 300), rng.uniform(0, 0.1, 300)])   # the plane x = 0
    carried = np.tile([0.0, 0.0, 1.0], (300, 1))                                                 # not its normals
    cloud = Cloud(face, np.full((300, 3), 0.5), viewpoint=np.array([-1.0, 0.05, 0.05]), normals=carried)
    grid = FeatureConfig(normal_bins=4, normal_frame="world", extents=False)
    pca = FeatureConfig(normal_bins=4, normal_frame="world", extents=False, normal_method="pca")
    assert cluster_features(cloud, grid)[-4:] == pytest.approx([0, 0, 0, 1])    # nz = 1 from the carried normals
    assert cluster_features(cloud, pca)[-12:-8] == pytest.approx([1, 0, 0, 0])  # nx = -1 from Open3D's
    with pytest.raises(WorkbookError, match="normal_method"):
        FeatureConfig(normal_method="integral").validate()


def test_normals_must_come_one_per_point_of_each_cluster():
    rng = np.random.default_rng(10)
    a = Cloud(rng.random((5, 3)), rng.random((5, 3)))
    b = Cloud(rng.random((7, 3)), rng.random((7, 3)))
    with pytest.raises(WorkbookError, match="one normal per point"):
        features_of([a, b], FeatureConfig(), [np.ones((6, 3)), np.ones((6, 3))])
    assert FeatureConfig(normal_max_nn=10).normals_key() == FeatureConfig().normals_key()   # not used by grid normals
    assert FeatureConfig(normal_method="pca", normal_step=5).normals_key() == FeatureConfig(normal_method="pca").normals_key()


def test_the_features_normals_are_their_own_stage_of_the_pipeline(world3):
    """perceive makes the same clusters with or without the features' normals
    stage; with it (grid normals) each cluster point carries a unit normal
    facing the camera, and the stage is listed after the voxel grid; a PCA
    configuration does not ask for it."""
    from workbook.perception import perceive
    scene, frame, cloud = world3
    plain, with_normals = perceive(cloud), perceive(cloud, normals=GridNormals())
    assert all(c.normals is None for c in plain.clusters)
    assert [len(c) for c in plain.clusters] == [len(c) for c in with_normals.clusters] and len(plain.clusters) == 8
    for a, b in zip(plain.clusters, with_normals.clusters):
        np.testing.assert_array_equal(a.points, b.points)
        np.testing.assert_allclose(np.linalg.norm(b.normals, axis=1), 1.0)
        assert np.all(np.sum(b.normals * (b.viewpoint - b.points), axis=1) > 0)   # facing the camera
    names = [s.name for s in with_normals.stages]
    assert names.index("normals") == names.index("voxel") + 1 and "normals" not in [s.name for s in plain.stages]
    pca = perceive(cloud, normals=GridNormals(FeatureConfig(normal_method="pca")))
    assert "normals" not in [s.name for s in pca.stages] and pca.clusters[0].normals is None
