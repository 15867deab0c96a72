"""Capture (seeded, parallel, resumable) and the classifier (study, skops
storage with a card, refusals)."""
import json
import pickle
import shutil
import warnings
from dataclasses import replace

import numpy as np
import pytest
from conftest import digest

from workbook import quick
from workbook.learning import (CaptureConfig, capture, load_capture, card_path, load_model, save_training_report,
    dataset_features, partial_features, partial_views, train)
from workbook.world import load_catalogue
from workbook.base import Backend, WorkbookError, resource_dir
from workbook.perception import FeatureConfig, features_of

SMALL = dict(samples_per_object=6, seed=3)


@pytest.fixture(scope="module")
def small_capture(tmp_path_factory):
    out = tmp_path_factory.mktemp("capture")
    manifest = capture(out, workers=2, progress=False, config=CaptureConfig(chunk=3, **SMALL))
    return out, manifest


def test_capture_stores_one_cluster_per_view_of_every_object(small_capture):
    out, manifest = small_capture
    data = load_capture(out)
    assert manifest["complete"] and manifest["missed"] == 0
    assert np.bincount(data["labels"]).tolist() == [6] * 8
    assert all(len(c) >= 20 for c in data["clusters"])
    assert all(c.normals.shape == c.points.shape for c in data["clusters"])


def reference_features(cluster, normals, config=FeatureConfig()):
    """One cluster's features as the module doc of workbook.perception._features defines them, computed
    with other code: matplotlib's HSV and NumPy's histograms of the colours, the normals turned into the
    view frame by SciPy's rotation (+x from the camera to the centroid) and histogrammed, and the
    principal-axis extents from an SVD of the centred points (sorted, longest first)."""
    from matplotlib.colors import rgb_to_hsv
    from scipy.spatial.transform import Rotation
    assert (config.colour_space, config.normal_frame, config.extents) == ("hsv", "view", True)
    n = len(cluster)
    hsv = rgb_to_hsv(np.clip(cluster.colors, 0.0, 1.0))
    colour = [np.histogram(hsv[:, a], config.colour_bins, config.colour_range)[0] / n for a in range(3)]
    centre = cluster.points.mean(axis=0)
    bearing = np.arctan2(*(centre - cluster.viewpoint)[[1, 0]])
    turned = Rotation.from_euler("z", -bearing).apply(np.asarray(normals, float))
    normal = [np.histogram(turned[:, a], config.normal_bins, config.normal_range)[0] / n for a in range(3)]
    centred = cluster.points - centre
    axes = np.linalg.svd(centred, full_matrices=False)[2]
    sides = np.sort(np.ptp(centred @ axes.T, axis=0))[::-1]
    return np.concatenate(colour + normal + [sides])


def test_training_reuses_the_captured_grid_normals_and_refuses_other_grid_settings(small_capture):
    out, _ = small_capture
    data = load_capture(out)
    X, *_ = dataset_features(out, cache=False)
    # against a reference computed here another way, from each stored cluster and its stored normals
    reference = np.stack([reference_features(c, c.normals) for c in data["clusters"]])
    np.testing.assert_allclose(X, reference, rtol=0, atol=1e-9)          # the stored normals, as perception made them
    pca, *_ = dataset_features(out, FeatureConfig(normal_method="pca"), cache=False)   # Open3D's, from the points
    assert pca.shape == X.shape and not np.allclose(pca, X)
    with pytest.raises(WorkbookError, match="capture again"):
        dataset_features(out, FeatureConfig(normal_step=3), cache=False)


def test_the_same_seed_gives_the_same_capture_whatever_the_workers(small_capture, tmp_path):
    """Two workers, or one running every chunk in this process in the one PyBullet client it empties for
    each chunk: the same data. And the capture leaves that client closed."""
    import pybullet as pb
    def connected():
        return {c for c in range(64) if pb.isConnected(c)}
    out, manifest = small_capture
    before = connected()
    again = capture(tmp_path / "again", workers=1, progress=False, config=CaptureConfig(chunk=3, **SMALL))
    assert again["data_hash"] == manifest["data_hash"]
    assert connected() == before
    other = capture(tmp_path / "other", workers=1, progress=False,
                    config=CaptureConfig(chunk=3, samples_per_object=6, seed=4))
    assert other["data_hash"] != manifest["data_hash"]


def test_a_chunk_in_the_reused_client_is_the_chunk_in_a_new_one():
    """A worker's chunks share its thread's spare PyBullet client, emptied for each: a chunk made there
    after chunks of other objects and of the floating mode has the bits of the same chunk made in a
    client connected for it."""
    from workbook.learning import chunk_arrays
    from workbook.sim import close_spare_client
    config = CaptureConfig(samples_per_object=3, chunk=3, seed=5)
    close_spare_client()
    fresh = chunk_arrays(None, "snacks", 6, 0, config)
    chunk_arrays(None, "book", 3, 0, config)
    chunk_arrays(None, "glue", 4, 0, replace(config, mode="floating"))
    again = chunk_arrays(None, "snacks", 6, 0, config)
    close_spare_client()
    assert len(fresh["views"]) == 3 and set(fresh) == set(again)
    for key in fresh:
        assert np.array_equal(fresh[key], again[key]), key


def test_a_killed_capture_resumes_where_it_stopped(small_capture, tmp_path):
    out, manifest = small_capture
    copy = tmp_path / "resumed"
    shutil.copytree(out, copy)
    chunks = sorted((copy / "chunks").glob("*.npz"))
    for chunk in chunks[::3]:          # as if the capture had died before these
        chunk.unlink()
    (copy / "capture.json").write_text(json.dumps({**json.loads((copy / "capture.json").read_text()),
                                                   "complete": False}))
    resumed = capture(copy, workers=1, progress=False, config=CaptureConfig(chunk=3, **SMALL))
    assert resumed["chunks_this_run"] == len(chunks[::3])
    assert resumed["data_hash"] == manifest["data_hash"]


def test_a_capture_folder_refuses_other_settings(small_capture):
    out, _ = small_capture
    with pytest.raises(WorkbookError, match="capture.json.*other settings"):
        capture(out, workers=1, progress=False, config=CaptureConfig(chunk=3, samples_per_object=6, seed=99))


@pytest.fixture(scope="module")
def small_model(small_capture, tmp_path_factory):
    out, _ = small_capture
    folder = tmp_path_factory.mktemp("model")
    card = train(out, folder / "small.skops", Cs=(0.1, 10.0), k=3, sizes=(3, 6))
    save_training_report(card, folder / "report")
    return folder / "small.skops", card


def test_training_writes_a_model_and_its_card(small_model):
    path, card = small_model
    on_disk = json.loads(card_path(path).read_text())
    assert on_disk == json.loads(json.dumps(card))
    assert on_disk["classes"] == load_catalogue().names
    assert on_disk["features"]["key"] == FeatureConfig().key()
    assert len(on_disk["grid"]) == 4 * 2 and len(on_disk["cv"]["scores"]) == 3
    assert set(on_disk["versions"]) >= {"numpy", "scikit-learn", "skops", "open3d"}
    assert on_disk["capture"]["seed"] == 3
    for name in ("confusion_raw.png", "confusion_normalised.png", "grid.png"):
        assert (path.parent / "report" / name).stat().st_size > 5000


def test_retraining_with_the_same_seed_gives_the_same_scores_and_bytes(small_capture, small_model, tmp_path):
    out, _ = small_capture
    path, card = small_model
    again = train(out, tmp_path / "again.skops", Cs=(0.1, 10.0), k=3, sizes=(3, 6))
    assert again["cv"] == card["cv"] and again["grid"] == card["grid"]
    assert digest(tmp_path / "again.skops") == digest(path)


def test_training_reads_the_capture_once(small_capture, tmp_path, monkeypatch):
    """The features, the partial views and the card's manifest come from one read of the capture
    (it read the folder three times: every chunk file loaded and checked again each time)."""
    from workbook.learning import _training as training
    out, _ = small_capture
    reads = []
    monkeypatch.setattr(training, "load_capture", lambda folder: reads.append(folder) or load_capture(folder))
    train(out, tmp_path / "once.skops", Cs=(0.1,), k=3, sizes=(3,))
    assert len(reads) == 1


def test_loading_refuses_a_model_made_for_other_features(small_model):
    path, _ = small_model
    with pytest.raises(WorkbookError, match="other features.*python -m workbook train"):
        load_model(path, FeatureConfig(colour_bins=8))


def test_loading_refuses_a_pickle(tmp_path, small_model):
    path, _ = small_model
    model = load_model(path).pipeline
    bad = tmp_path / "model.pkl"
    bad.write_bytes(pickle.dumps(model))
    with pytest.raises(WorkbookError, match="refusing a pickle"):
        load_model(bad)
    disguised = tmp_path / "model.skops"
    disguised.write_bytes(pickle.dumps(model))
    with pytest.raises(WorkbookError, match="refusing a pickle"):
        load_model(disguised)


def test_loading_refuses_corrupted_and_foreign_files(tmp_path, small_model):
    path, _ = small_model
    broken = tmp_path / "broken.skops"
    broken.write_bytes(path.read_bytes()[:2000])
    shutil.copy(card_path(path), card_path(broken))
    with pytest.raises(WorkbookError, match="corrupted"):
        load_model(broken)
    text = tmp_path / "text.skops"
    text.write_text("hello")
    with pytest.raises(WorkbookError, match="not a skops model"):
        load_model(text)
    lonely = tmp_path / "lonely.skops"
    shutil.copy(path, lonely)
    with pytest.raises(WorkbookError, match="card"):
        load_model(lonely)
    bad_card = tmp_path / "badcard.skops"
    shutil.copy(path, bad_card)
    card_path(bad_card).write_text("{not json")
    with pytest.raises(WorkbookError, match="not valid"):
        load_model(bad_card)


def test_the_default_model_labels_every_object_of_the_test_worlds():
    from workbook.sim import Camera, frame_to_cloud, build_scene
    from workbook.perception import GridNormals, features_of, match_clusters, perceive
    classifier = load_model(resource_dir("models") / "default.skops")
    card = classifier.card
    # docs/classifier.md: linear SVC, C = 0.01, cross-validated at 0.9998 +/- 0.0005 on 4 000 views, one soap
    # view called soap2 (the retraining test, in make test-full, shows that training on the default capture
    # gives this card again)
    assert (card["model"]["kernel"], card["model"]["C"], card["capture"]["views"]) == ("linear", 0.01, 4000)
    assert (f"{card['cv']['mean']:.4f}", f"{card['cv']['std']:.4f}") == ("0.9998", "0.0005")
    confusion = np.array(card["confusion"])
    assert confusion.trace() == 3999 and confusion[card["classes"].index("soap"), card["classes"].index("soap2")] == 1
    # and its unknown-object test: 100 reference views per class, the 98th percentile of the held-out views
    assert (card["novelty"]["per_class"], card["novelty"]["quantile"]) == (100, 0.98)
    for world, expected in ((1, 3), (2, 5), (3, 8)):
        with build_scene(world) as scene:
            cloud = frame_to_cloud(Camera.from_scene(scene).render(seed=0))
        result = perceive(cloud, normals=GridNormals())
        truth = [m.object for m in match_clusters(result, cloud)]
        predicted = [classifier.classes[i] for i in classifier.pipeline.predict(features_of(result.clusters))]
        assert len(truth) == expected and predicted == truth, (world, predicted, truth)


@pytest.mark.skipif(quick(), reason="the full default capture and training take about 90 s; run without WORKBOOK_QUICK")
def test_retraining_the_default_model_reproduces_its_card_and_file(tmp_path):
    card = json.loads((resource_dir("models") / "default.card.json").read_text())
    manifest = capture(tmp_path, samples_per_object=card["capture"]["samples_per_object"],
                       seed=card["capture"]["seed"], progress=False)
    assert manifest["data_hash"] == card["capture"]["data_hash"]
    again = train(tmp_path, tmp_path / "again.skops", seed=card["model"]["seed"])
    assert again["capture"]["feature_hash"] == card["capture"]["feature_hash"], (
        "the same capture gives other features than the default model was trained on: if the features' code "
        "changed on purpose, retrain it (python -m workbook capture, then python -m workbook train)")
    assert again["cv"] == card["cv"] and again["grid"] == card["grid"]
    assert digest(tmp_path / "again.skops") == digest(resource_dir("models") / "default.skops")
    assert digest(tmp_path / "again.novelty.npz") == digest(resource_dir("models") / "default.novelty.npz")
    assert {**again["novelty"], "file": None} == {**card["novelty"], "file": None}   # the file is named after the model


def test_floating_capture_sees_the_object_alone_in_mid_air(tmp_path):
    manifest = capture(tmp_path, samples_per_object=3, seed=1, workers=1, progress=False, mode="floating")
    data = load_capture(tmp_path)
    assert manifest["config"]["mode"] == "floating" and manifest["missed"] == 0
    assert np.bincount(data["labels"]).tolist() == [3] * 8
    lowest = min(c.points[:, 2].min() for c in data["clusters"])
    assert lowest > 0.61 + 0.02  # nothing rests on the table: there is none


def test_capture_cli_json_and_bad_input(tmp_path):
    import subprocess
    import sys
    proc = subprocess.run([sys.executable, "-m", "workbook", "capture", "--samples-per-object", "2", "--out",
                           str(tmp_path / "c"), "--workers", "1", "--json"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["views"] == 16
    proc = subprocess.run([sys.executable, "-m", "workbook", "train", "--data", str(tmp_path / "nothing"), "--json"],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "capture.json is missing" in proc.stderr and proc.stdout == ""


def test_overwrite_replaces_a_capture_made_with_other_settings(small_capture, tmp_path):
    out, _ = small_capture
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    other = CaptureConfig(chunk=3, samples_per_object=2, seed=9)
    manifest = capture(copy, workers=1, progress=False, config=other, overwrite=True)
    assert manifest["views"] == 16 and manifest["config"]["seed"] == 9
    assert len(list((copy / "chunks").glob("*.npz"))) == 8


# --- the unknown-object test on partial views (issue 16, Build 3) ---------------------------

def test_partial_views_keep_40_to_100_percent_on_one_side_of_a_vertical_plane(small_capture):
    out, _ = small_capture
    clusters = load_capture(out)["clusters"]
    keep = partial_views(clusters, seed=0)
    shares = np.array([len(k) / len(c) for k, c in zip(keep, clusters)])
    assert shares.min() >= 0.4 - 1 / min(len(c) for c in clusters) and shares.max() <= 1.0
    assert shares.std() > 0.1                                        # drawn, not one share for all
    angles = np.linspace(-np.pi, np.pi, 7200, endpoint=False)
    directions = np.stack([np.cos(angles), np.sin(angles)])          # (2, 7200) horizontal unit vectors
    for k, c in zip(keep, clusters):     # one side of a vertical plane: along some horizontal direction, every
        along = c.points[:, :2] @ directions                          # kept point comes before every cut one
        gone = np.setdiff1d(np.arange(len(c)), k)
        if len(gone):
            assert np.any(along[k].max(axis=0) <= along[gone].min(axis=0) + 1e-4)
    again = partial_views(clusters, seed=0)
    assert all(np.array_equal(a, b) for a, b in zip(keep, again))   # seeded
    X, *_ = dataset_features(out, cache=False)
    assert partial_features(out).shape == X.shape


def test_the_default_model_calibrated_its_unknown_test_on_partial_views_too():
    card = json.loads((resource_dir("models") / "default.card.json").read_text())["novelty"]
    # 100 reference views per class and their partial views; the 98th percentile of the 3 200 held-out views'
    # distances and of their partial views' (40-100% of the points)
    assert (card["per_class"], card["partial_fraction"], card["partial_views"]) == (100, [0.4, 1.0], 4000)
    classifier = load_model(resource_dir("models") / "default.skops")
    assert len(classifier.novelty.reference) == 2 * 100 * len(classifier.classes)
    print("threshold", card["threshold"])
    assert card["threshold"] == pytest.approx(1.8592)


def test_a_partly_hidden_glue_is_labelled_glue(tmp_path):
    """The glue with the snacks box in front of it, under two fifths of it in view (174 of its 448 pixels),
    is labelled glue, its colour histogram within the unknown-object threshold of a reference view.
    Measured (the model of capture version 9): 1.767 against the threshold 1.859. A partly hidden object
    sits near that line: with the snacks 2 mm nearer the glue (167 pixels in view) it is 1.903, called
    unknown, and at 153 pixels 1.831 again (the model of capture version 8 knew it at 146 pixels, the new
    one does not). Where the line falls moves with the reference views drawn, which is why the next test
    counts many pieces instead."""
    from workbook.sim import Camera, frame_to_cloud, build_scene
    from workbook.perception import match_clusters
    from workbook.recognition import default_classifier, recognize
    glue = "  - {name: glue, pose: [0.66, -0.02, 0.61, 0.0]}\n"
    snacks = "  - {name: snacks, pose: [0.490, 0.0, 0.61, 1.5708]}\n"    # in front of it, seen from the robot
    pixels = {}
    for name, objects in (("alone", glue), ("hidden", snacks + glue)):
        world = tmp_path / f"{name}.yaml"
        world.write_text(f"name: {name}\ntest_scene_num: 3\nobjects:\n{objects}")
        with build_scene(world) as scene:
            cloud = frame_to_cloud(Camera.from_scene(scene).render(seed=0))
        pixels[name] = cloud.label_counts()["glue"]
    rec = recognize(cloud)
    found = [i for i, m in enumerate(match_clusters(rec.perception, cloud)) if m.object == "glue"]
    threshold = default_classifier().novelty.threshold
    print("glue in view", pixels, "novelty", rec.novelty[found], "threshold", threshold)
    assert 0.25 < pixels["hidden"] / pixels["alone"] < 0.4                  # about a third of it in view
    assert len(found) == 1 and rec.labels[found[0]] == "glue" and rec.novelty[found[0]] <= threshold


def test_the_partial_reference_views_keep_more_hidden_pieces_known():
    """The unknown-object test keeps a partial view of each reference view beside the whole one
    (learning.fit_novelty), since an object partly hidden by a neighbour is still itself. On the clusters
    of worlds 1 to 3, each cut 20 times to 10-40% of its points by a vertical plane (learning.partial_views,
    as a neighbour in front would leave it): with the partial views, fewer pieces are called unknown, and
    of those they keep known more are labelled right than wrong. Measured (the model of capture version 9):
    247 right, 39 unknown, 34 wrong of 320, against 244, 43 and 33 (version 8's model: 261, 38, 21 against
    256, 43, 21)."""
    from workbook.sim import Camera, frame_to_cloud, build_scene
    from workbook.perception import match_clusters
    from workbook.recognition import default_classifier, recognize
    from workbook.learning import partial_views
    model = default_classifier()
    half = len(model.novelty.reference) // 2                   # fit_novelty: the whole views first, then theirs
    assert np.array_equal(model.novelty.labels[:half], model.novelty.labels[half:])
    whole_only = replace(model, novelty=replace(model.novelty, reference=model.novelty.reference[:half],
                                                labels=model.novelty.labels[:half]))
    counts = {"with": np.zeros(3, int), "whole": np.zeros(3, int)}     # right, unknown, wrong
    for world in (1, 2, 3):
        with build_scene(world) as scene:
            cloud = frame_to_cloud(Camera.from_scene(scene).render(seed=0))
        rec = recognize(cloud, classifier=model)
        truth = [m.object for m in match_clusters(rec.perception, cloud)]
        for seed in range(20):
            keep = partial_views(rec.perception.clusters, seed, (0.1, 0.4))
            pieces = [c.select(k) for c, k in zip(rec.perception.clusters, keep)]
            for key, classifier in (("with", model), ("whole", whole_only)):
                for label, t in zip(classifier.label(pieces)[0], truth):
                    counts[key][0 if label == t else 1 if label == "unknown" else 2] += 1
    print("right, unknown, wrong: with the partial views", counts["with"], "whole views alone", counts["whole"])
    assert counts["with"].sum() == counts["whole"].sum() == 320
    assert counts["with"][1] < counts["whole"][1]
    assert counts["with"][0] - counts["whole"][0] > counts["with"][2] - counts["whole"][2]


@pytest.mark.parametrize("given, field", [
    (dict(config=CaptureConfig(samples_per_object=4), samples_per_object=8), "samples_per_object"),
    (dict(config=CaptureConfig(seed=1), seed=2), "seed"),
    (dict(config=CaptureConfig(mode="table"), mode="floating"), "mode"),
    (dict(backend=Backend(workers=1), workers=2), "workers"),
])
def test_capture_refuses_a_setting_given_twice_instead_of_choosing_one(tmp_path, given, field):
    with pytest.raises(WorkbookError, match=f"given both .*{field}") as caught:
        capture(tmp_path / "out", progress=False, **given)
    assert caught.value.field == field
    assert not (tmp_path / "out").exists()      # refused before anything is written


def _placed(scene, spec, config, rng):
    """A body of catalogue object `spec` at a random resting pose (learning.random_pose), as `scene`'s one object."""
    import pybullet as pb
    from workbook.learning import random_pose
    from workbook.sim import object_body
    from workbook.world import Placement
    origin, quat = random_pose(rng, spec, config, scene.world.tables["main"].height)
    rpy = pb.getEulerFromQuaternion(quat)
    body = object_body(scene.client, spec, Placement(spec.name, (*origin, rpy[2], rpy[0], rpy[1])))
    scene.adopt({spec.name: body}, {spec.name: spec})
    return body


def test_a_capture_view_keeps_of_the_object_what_a_scene_keeps():
    """Capture version 9 draws no table (it collides, unseen), takes away what is within ransac_distance of
    its known top (learning.above_table) and renders a window of CAPTURE_MARGIN around the object. On noisy
    views of every object, a third of them lying, each pose seen twice: in a scene as the test worlds are
    built (chunk_scene: the table, the floor, the boxes, all drawn) through the whole pipeline with RANSAC, in
    version 7's wide window, where RANSAC finds the table; and as the capture sees it. No pixel of the
    capture's frame is anything but the object (or speckle); the largest clusters stand for as many raw
    points, to within 1% over all views and 3% in each, and their centroids are within 3 mm; the capture's
    window holds the whole cluster (none of its pixels on the window's edge). The two frames' noise is drawn
    for other pixels, so they differ by its draws: three seeds of the snacks view that differs most (2.7%)
    give 3 107 to 3 159 raw points in the scene and 3 172 to 3 191 in the capture."""
    import pybullet as pb
    from workbook.geometry import BACKGROUND
    from workbook.learning import (CAPTURE_MARGIN, CAPTURE_ORDER, CAPTURE_PARAMS, FLOATING_MARGIN, above_table,
                                   capture_scene, chunk_scene)
    from workbook.perception import perceive
    from workbook.sim import Camera, aabb_corners, frame_to_cloud
    catalogue, config = load_catalogue(None), CaptureConfig(lying_fraction=0.35)
    raw, apart = [], []
    with capture_scene(None) as lean, chunk_scene(None) as whole:
        top = lean.world.tables["main"].height
        for k, name in enumerate(catalogue.names * 2):
            torso = np.random.default_rng(100 + k).uniform(*config.torso)
            clusters = []
            for scene, margin in ((whole, FLOATING_MARGIN), (lean, CAPTURE_MARGIN)):
                body = _placed(scene, catalogue[name], config, np.random.default_rng(100 + k))
                camera = Camera.from_scene(scene, torso=torso)
                window = camera.window_around(aabb_corners(scene, body), margin=margin)
                frame = camera.render(seed=k, window=window)
                pb.removeBody(body, physicsClientId=scene.client)
                cloud = frame_to_cloud(frame)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    if scene is whole:
                        clusters.append(max(perceive(cloud, CAPTURE_PARAMS).clusters, key=len))
                    else:
                        assert not np.any(frame.labels[np.isfinite(frame.depth)] == BACKGROUND), name
                        clusters.append(max(perceive(above_table(cloud, top, CAPTURE_PARAMS.ransac_distance),
                                                     CAPTURE_PARAMS, order=CAPTURE_ORDER).clusters, key=len))
            full, known = clusters
            raw.append((full.weights.sum(), known.weights.sum()))       # raw points before the voxel grid
            centre = [np.average(c.points, axis=0, weights=c.weights) for c in (full, known)]
            apart.append(float(np.linalg.norm(centre[0] - centre[1])))
            u0, v0, w, h = window
            v, u = np.divmod(known.pixels, camera.intrinsics.width)
            assert (u > u0).all() and (u < u0 + w - 1).all() and (v > v0).all() and (v < v0 + h - 1).all(), name
    raw = np.array(raw)
    shares = np.abs(raw[:, 0] - raw[:, 1]) / raw[:, 0]
    print("raw points apart, per view", shares.round(4).tolist(), "in all", raw.sum(axis=0).tolist())
    print("centroids apart (m)", np.round(apart, 4).tolist())
    assert abs(raw[:, 1].sum() / raw[:, 0].sum() - 1) <= 0.01 and shares.max() <= 0.03, shares
    assert max(apart) < 0.003, apart


def test_the_capture_scene_leaves_out_only_what_the_pipeline_takes_away():
    """capture_scene holds world 1's main table alone, and draws nothing of it (chunk_scene, where the clutter
    scenes start, draws the floor, the boxes and the side tables too). Rendered without noise in windows wider
    than any capture's (a margin of 1, the object's size on every side), capture views hold fewer points in
    all, and the same points above the table (above_table) inside the pass-through box in both, pixel for
    pixel."""
    import pybullet as pb
    from workbook.learning import CAPTURE_PARAMS, above_table, capture_scene, chunk_scene
    from workbook.sim import NO_NOISE, Camera, aabb_corners, frame_to_cloud
    catalogue, config = load_catalogue(None), CaptureConfig(lying_fraction=0.5)
    low, high = np.array(CAPTURE_PARAMS.box).T
    with capture_scene(None) as lean, chunk_scene(None) as whole:
        assert set(lean.static) == {"table:main"} and {"floor", "table:main", "box:left"} <= set(whole.static)
        top = lean.world.tables["main"].height
        for k, name in enumerate(catalogue.names):
            torso, clouds = np.random.default_rng(k).uniform(*config.torso), []
            for scene in (lean, whole):
                body = _placed(scene, catalogue[name], config, np.random.default_rng(k))
                camera = Camera.from_scene(scene, torso=torso)
                window = camera.window_around(aabb_corners(scene, body), margin=1.0)
                clouds.append(frame_to_cloud(camera.render(noise=NO_NOISE, window=window)))
                pb.removeBody(body, physicsClientId=scene.client)
            assert len(clouds[0]) < len(clouds[1]), name
            kept, full = (above_table(c, top, CAPTURE_PARAMS.ransac_distance) for c in clouds)
            inside = [np.all((c.points >= low) & (c.points <= high), axis=1) for c in (kept, full)]
            assert inside[0].sum() > 100, name
            np.testing.assert_array_equal(kept.pixels[inside[0]], full.pixels[inside[1]])
            np.testing.assert_array_equal(kept.points[inside[0]], full.points[inside[1]])
            np.testing.assert_array_equal(kept.colors[inside[0]], full.colors[inside[1]])


def test_a_capture_view_settles_until_the_object_is_still():
    """capture_view stops the physics once the object is still (sim.Scene.step_until_still), at most
    CaptureConfig.settle. On 48 drops of every object, a quarter lying: on average fewer than half the
    steps of the full settle, and where it stops the object is within 0.5 mm and 0.5 degrees of where the
    full settle leaves it."""
    import pybullet as pb
    from workbook.learning import capture_scene
    from workbook.sim import TIME_STEP
    catalogue, config = load_catalogue(None), CaptureConfig()
    limit, taken = int(round(config.settle / TIME_STEP)), []
    with capture_scene(None) as scene:
        for k in range(48):
            name = catalogue.names[k % 8]
            body = _placed(scene, catalogue[name], config, np.random.default_rng(k))
            taken.append(scene.step_until_still(config.settle, [body]))
            p, q = pb.getBasePositionAndOrientation(body, physicsClientId=scene.client)
            scene.step_n(limit - taken[-1])
            p1, q1 = pb.getBasePositionAndOrientation(body, physicsClientId=scene.client)
            pb.removeBody(body, physicsClientId=scene.client)
            assert np.linalg.norm(np.subtract(p, p1)) < 0.0005, name
            assert np.degrees(2 * np.arccos(min(1.0, abs(float(np.dot(q, q1)))))) < 0.5, name
    print("steps taken", taken)
    assert np.mean(taken) < limit / 2 and max(taken) <= limit
