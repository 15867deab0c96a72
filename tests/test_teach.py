"""The teaching helpers of notebooks 05 and 06 on clusters whose answers are known."""
import numpy as np
import pytest

from workbook import learning as teach
from workbook.learning import cross_validate, make_model
from workbook.geometry import Cloud
from workbook.perception import FeatureConfig, features_of

NAMES = ["red", "green", "blue", "green2"]   # green2 is green's look-alike: the same colours and faces
HUES = {"red": (0.9, 0.1, 0.1), "green": (0.1, 0.8, 0.2), "blue": (0.1, 0.2, 0.9), "green2": (0.1, 0.8, 0.2)}


def views(per_class=10, seed=0):
    """`per_class` noisy views of each of NAMES: points (metres) on a plane
    facing the viewpoint, coloured by the class's colour plus noise."""
    rng = np.random.default_rng(seed)
    clusters, labels = [], []
    for k, name in enumerate(NAMES):
        for _ in range(per_class):
            n = int(rng.integers(80, 120))
            points = np.c_[rng.uniform(0.5, 0.6, n), rng.uniform(-0.05, 0.05, n), rng.uniform(0.8, 0.9, n)]
            colors = np.clip(np.array(HUES[name]) + rng.normal(0, 0.05, (n, 3)), 0, 1)
            normals = np.tile([-1.0, 0.0, 0.0], (n, 1)) + rng.normal(0, 0.05, (n, 3))
            normals /= np.linalg.norm(normals, axis=1, keepdims=True)
            clusters.append(Cloud(points, colors, viewpoint=np.zeros(3), normals=normals))
            labels.append(k)
    return clusters, np.array(labels)


def test_parts_and_columns_name_each_part_of_the_feature_vector():
    config = FeatureConfig(colour_bins=8, normal_bins=4)
    spans = teach.parts(config)
    assert spans == {"colour": slice(0, 24), "normals": slice(24, 36), "extents": slice(36, 39)}
    assert "extents" not in teach.parts(FeatureConfig(extents=False))
    assert teach.columns(config, ("colour",)).tolist() == list(range(24))
    assert teach.columns(config, ("normals", "extents")).tolist() == list(range(24, 39))
    with pytest.raises(ValueError, match="extents"):
        teach.columns(FeatureConfig(extents=False), ("colour", "extents"))


def test_features_rebin_the_normals_the_clusters_carry():
    clusters, _ = views(per_class=2)
    config = FeatureConfig(colour_bins=8, normal_bins=4, extents=False)
    X = teach.features(clusters, config)
    np.testing.assert_array_equal(X, features_of(clusters, config, [c.normals for c in clusters]))
    # Open3D's normals of a random box of points are not the stored ones, so the histograms differ.
    assert not np.array_equal(X, features_of(clusters, FeatureConfig(colour_bins=8, normal_bins=4, extents=False,
                                                                     normal_method="pca")))


def test_compare_scores_every_choice_on_the_same_folds():
    clusters, y = views()
    X = teach.features(clusters, FeatureConfig(colour_bins=8, normal_bins=4, extents=False))
    noise = np.random.default_rng(1).random(X.shape)
    scores = teach.compare(y, matrices={"features": X, "again": X.copy(), "noise": noise})
    assert scores["features"] == scores["again"]   # the same data and folds give the same score
    assert scores["features"] == pytest.approx(cross_validate(make_model("linear", 1.0), X, y).mean())
    assert scores["noise"] < scores["features"] - 0.2
    models = teach.compare(y, X=X, models={"linear": ("linear", 1.0), "poly, C=0.01": ("poly", 0.01)})
    assert models["linear"] == scores["features"]
    with pytest.raises(ValueError):
        teach.compare(y, X=X, matrices={"features": X}, models={"linear": ("linear", 1.0)})


def test_score_confuses_only_the_look_alike_pair():
    clusters, y = views()
    result = teach.score(clusters, y, FeatureConfig(colour_bins=8, normal_bins=4, extents=False))
    raw = result["raw"]
    assert raw.shape == (4, 4) and raw.sum() == len(y)
    assert result["accuracy"] == pytest.approx(np.trace(raw) / len(y))
    green, green2 = NAMES.index("green"), NAMES.index("green2")
    # red and blue are always right; green and green2 look the same, so some of their views are swapped
    assert raw[0, 0] == 10 and raw[2, 2] == 10
    assert raw[green, green2] + raw[green2, green] > 0
    assert teach.off_diagonal(raw) == teach.look_alike_errors(raw, NAMES, (("green", "green2"),))
    assert teach.confused_pairs(raw, NAMES)[0][1:] == ("green", "green2")
    # colour alone gives the same answer here: the normals are the same for every class
    only = teach.score(clusters, y, FeatureConfig(colour_bins=8, normal_bins=4, extents=False), use=("colour",))
    assert only["raw"][0, 0] == 10 and only["raw"][2, 2] == 10


def test_difference_is_one_score_minus_the_other_on_the_same_folds():
    clusters, y = views()
    config = FeatureConfig(colour_bins=8, normal_bins=4, extents=False)
    colour = teach.score(clusters, y, config, use=("colour",))["accuracy"]
    normals = teach.score(clusters, y, config, use=("normals",))["accuracy"]
    assert colour - normals > 0.2   # every class has the same faces here, so the normals tell nothing
    assert teach.difference(clusters, y, {"use": ("colour",)}, {"use": ("normals",)}, config=config) == \
        pytest.approx(colour - normals)
    assert teach.difference(clusters, y, {"use": ("normals",)}, {"use": ("colour",)}, config=config) == \
        pytest.approx(normals - colour)


def test_confused_pairs_count_both_ways_and_leave_out_pairs_never_confused():
    raw = np.array([[5, 2, 0], [1, 6, 0], [0, 3, 4]])
    assert teach.confused_pairs(raw, ["a", "b", "c"]) == [(3, "a", "b"), (3, "b", "c")]
    assert teach.confused_pairs(raw, ["a", "b", "c"], top=1) == [(3, "a", "b")]
    assert teach.confused_pairs(np.eye(3, dtype=int), ["a", "b", "c"]) == []
    assert teach.off_diagonal(raw) == 6
    assert teach.look_alike_errors(raw, ["a", "b", "c"], (("a", "b"),)) == 3


def test_teaching_set_captures_floating_views_of_every_object(tmp_path):
    data = teach.teaching_set(tmp_path / "teach", 1, seed=17, workers=1)
    assert np.bincount(data["labels"]).tolist() == [1] * len(data["names"]) and data["missed"] == 0
    import json
    manifest = json.loads((tmp_path / "teach" / "capture.json").read_text())
    assert manifest["config"]["mode"] == "floating" and manifest["config"]["seed"] == 17
    assert all(c.normals is not None and len(c.normals) == len(c) for c in data["clusters"])
    again = teach.teaching_set(tmp_path / "teach", 1, seed=17, workers=1)   # reused, and the same
    np.testing.assert_array_equal(teach.features(again["clusters"]), teach.features(data["clusters"]))


def test_plot_scores_draws_one_bar_per_choice_at_its_value():
    from workbook.view import plot_scores
    fig = plot_scores({"HSV": 0.9, "RGB": 0.6}, title="t")
    ax = fig.axes[0]
    assert [p.get_width() for p in ax.patches] == [0.9, 0.6]
    assert [t.get_text() for t in ax.get_yticklabels()] == ["HSV", "RGB"]
