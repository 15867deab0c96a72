"""The challenge world: looking around, the fused map, objects the model does
not know, and pick-and-place from the side tables."""
import shutil
from dataclasses import replace

import numpy as np
import pytest

from workbook.learning import novelty_path, UNKNOWN, fit_novelty, load_model, nearest_reference, partial_views
from workbook.base import DEFAULT_MODEL, WorkbookError
from workbook.perception import FeatureConfig
from workbook.jobs import run_scene
from workbook.recognition import (default_classifier, LOOK_YAWS, fuse, look_around, object_tables, perceive_tables,
    table_params)
from workbook.sim import build_scene
from workbook.world import load_world


def majority(cluster):
    labels = cluster.labels[cluster.labels >= 0]
    return cluster.names[int(np.bincount(labels).argmax())] if len(labels) else None


@pytest.fixture(scope="module")
def survey():
    with build_scene("challenge") as scene:
        views = look_around(scene)
        fused = fuse([v.cloud for v in views])
        found = perceive_tables(fused, scene.world, views)
        yield scene, views, fused, found


def test_looking_around_turns_the_base_and_the_camera_with_it(survey):
    scene, views, _, _ = survey
    assert [v.yaw for v in views] == pytest.approx(list(LOOK_YAWS), abs=0.01)
    assert views[0].forward[1] > 0.7 and views[1].forward[1] < -0.7 and views[2].forward[0] > 0.7
    assert scene.robot.base_yaw() == pytest.approx(0.0, abs=0.01)        # back to centre
    # each side view sees the objects of its own table and none of the other's
    left = set(views[0].cloud.names[i] for i in np.unique(views[0].cloud.labels[views[0].cloud.labels >= 0]))
    assert {"biscuits", "soap", "book", "glue"} <= left and not left & {"snacks", "soap2", "eraser"}


def test_fusing_merges_what_two_views_both_see(survey):
    _, views, fused, _ = survey
    once = fuse([views[0].cloud])
    twice = fuse([views[0].cloud, views[0].cloud])
    assert len(twice) == len(once)                 # the same surface twice: the same voxels
    assert len(fused) < sum(len(v.cloud) for v in views)


def test_every_object_appears_once_in_the_fused_map(survey):
    scene, _, _, found = survey
    truth = [majority(c) for c in found.clusters]
    expected = scene.world.names(include_distractors=True)
    assert sorted(truth) == sorted(expected)
    assert set(found.tables) == {"left", "right"}


def test_the_boxes_table_is_not_searched_and_each_table_gets_its_own_pass_through():
    world = load_world("challenge")
    assert set(object_tables(world)) == {"left", "right"}
    p = table_params(world.tables["right"])
    assert p.pass_z[0] == pytest.approx(0.75) and p.pass_y == pytest.approx((-0.96, -0.60))
    assert set(object_tables(load_world(3))) == {"main"}


def test_every_catalogue_object_is_recognised_and_no_distractor_gets_a_catalogue_name(survey):
    scene, _, _, found = survey
    labels, confidence, novelty = default_classifier().label(found.clusters)
    truth = [majority(c) for c in found.clusters]
    distractors = {p.name for p in scene.world.objects if p.distractor}
    for t, label in zip(truth, labels):
        if t in distractors:
            assert label == UNKNOWN, (t, label)
        else:
            assert label == t, (t, label)
    # the margin alone could not have told them apart: a threshold over every distractor's margin also
    # rejects right labels of the catalogue objects as a neighbour would hide them (20 cuts of each to 10-40%
    # of its points; measured with the model of capture version 9: 16 of 145, the distractors' margins
    # -6.18 to 0.57 and the objects' 1.007 to 1.161; with version 8's model, whose duck won by 3.92, all of them)
    needed = max(c for t, c in zip(truth, confidence) if t in distractors)
    objects = [(c, t) for c, t in zip(found.clusters, truth) if t not in distractors]
    right = lost = 0
    for seed in range(20):
        keep = partial_views([c for c, _ in objects], seed, (0.1, 0.4))
        pieces, margins, _ = default_classifier().label([c.select(k) for (c, _), k in zip(objects, keep)])
        for label, margin, (_, t) in zip(pieces, margins, objects):
            right += label == t
            lost += label == t and margin <= needed
    assert lost >= 0.1 * right > 0


def test_the_unknown_test_rejects_what_is_far_from_every_reference_view():
    rng = np.random.default_rng(0)
    config = FeatureConfig()
    n = 3 * config.colour_bins
    X = np.abs(rng.normal(0, 1, (400, config.size)))
    y = np.repeat([0, 1], 200)
    X[y == 1, :n] += 3.0
    test = fit_novelty(X, y, config, seed=0, per_class=50)
    assert len(test["reference"]) == 100 and test["threshold"] > 0
    near = X[:5, :n] + rng.normal(0, 0.01, (5, n))
    far = X[:5, :n] + 10.0
    d_near = nearest_reference(near, [0] * 5, test["reference"], test["labels"])
    d_far = nearest_reference(far, [0] * 5, test["reference"], test["labels"])
    assert np.all(d_near <= test["threshold"]) and np.all(d_far > test["threshold"])


def test_nearest_reference_is_the_smallest_distance_to_a_reference_of_the_same_label(rng=np.random.default_rng(3)):
    from scipy.spatial.distance import cdist
    reference, ref_labels = rng.random((60, 8)), np.repeat([0, 1, 2], 20)
    colours, labels = rng.random((9, 8)), np.array([2, 0, 1, 5, 0, 2, 1, 1, 0])   # label 5 has no reference
    d = cdist(colours, reference, metric="cityblock")
    d[labels[:, None] != ref_labels[None, :]] = np.inf
    np.testing.assert_array_equal(nearest_reference(colours, labels, reference, ref_labels), d.min(axis=1))
    assert nearest_reference(colours, labels, reference, ref_labels)[3] == np.inf
    assert nearest_reference(np.zeros((0, 8)), [], reference, ref_labels).shape == (0,)


def test_a_known_object_in_strange_colours_is_unknown():
    from workbook.sim import Camera, frame_to_cloud
    from workbook.perception import GridNormals, perceive
    with build_scene(1) as scene:
        cloud = frame_to_cloud(Camera.from_scene(scene).render(seed=0))
    clusters = perceive(cloud, normals=GridNormals()).clusters
    painted = [replace(c, colors=np.tile([1.0, 0.0, 1.0], (len(c), 1))) for c in clusters]
    assert UNKNOWN not in default_classifier().label(clusters)[0]
    assert default_classifier().label(painted)[0] == [UNKNOWN] * len(painted)


def test_a_model_whose_reference_does_not_match_its_card_is_refused(tmp_path):
    for f in (DEFAULT_MODEL, DEFAULT_MODEL.with_name("default.card.json"), novelty_path(DEFAULT_MODEL)):
        shutil.copy(f, tmp_path / f.name)
    novelty = load_model(tmp_path / "default.skops").novelty
    assert len(novelty.reference) == len(novelty.labels) > 0
    with np.load(tmp_path / "default.novelty.npz") as z:
        arrays = {k: z[k] for k in z.files}
    arrays["reference"][0, 0] += 1.0
    np.savez(tmp_path / "default.novelty.npz", **arrays)
    with pytest.raises(WorkbookError, match="does not match its model card"):
        load_model(tmp_path / "default.skops")
    (tmp_path / "default.novelty.npz").unlink()
    with pytest.raises(WorkbookError, match="missing"):
        load_model(tmp_path / "default.skops")


def test_the_challenge_world_is_sorted_from_the_side_tables():
    with build_scene("challenge") as scene:
        report = run_scene(scene)
    assert report.looked_around and report.requested == 8
    assert report.distractors_labelled == ()
    assert sorted(report.recognised) == sorted(load_world("challenge").names())
    assert report.placed_correctly == 8
    assert report.knocked_off == () and report.max_penetration_m <= 0.01
