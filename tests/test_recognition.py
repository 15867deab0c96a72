"""Recognition in the test worlds, the requests files, and their grader."""
import json
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from conftest import digest
import yaml

from workbook.recognition import (_recognise as recognition, DROPPED, JOINED, FragmentRule, find_fragments,
    default_classifier, grade, load_requests, place_slot, plan_requests, recognize, write_requests)
from workbook.sim import Camera, frame_to_cloud, build_scene
from workbook.learning import card_path, novelty_path, UNKNOWN, fit_novelty, load_model, make_model, save_model
from workbook.world import load_catalogue, load_boxes, load_pick_list, load_world
from workbook.base import DEFAULT_MODEL, WorkbookError
from workbook.perception import FeatureConfig, GridNormals, PerceptionParams, match_clusters, perceive


@pytest.fixture(scope="module")
def recognitions():
    out = {}
    for world in (1, 2, 3):
        with build_scene(world) as scene:
            cloud = frame_to_cloud(Camera.from_scene(scene).render(seed=0))
        out[world] = recognize(cloud)
    return out


@pytest.mark.parametrize("world, count", [(1, 3), (2, 5), (3, 8)])
def test_every_object_is_requested_with_the_right_arm_box_and_pick_pose(recognitions, tmp_path, world, count):
    spec = load_world(world)
    requests = plan_requests(recognitions[world], load_pick_list(world), spec.boxes, spec.test_scene_num)
    assert requests["not_found"] == [] and len(requests["object_list"]) == count
    path = write_requests(requests, tmp_path / f"output_{world}.yaml")
    report = grade(path, world)
    for row in report["rows"]:
        assert row["label_correct"] and row["arm_correct"] and row["box_correct"], row
        assert row["pick_error_cm"] <= 2.0, row
    assert report["summary"]["strict_score"] == 1.0 and report["summary"]["original_score"] == 1.0


def test_the_file_has_the_original_layout(recognitions, tmp_path):
    spec = load_world(1)
    path = write_requests(plan_requests(recognitions[1], load_pick_list(1), spec.boxes, 1), tmp_path / "o.yaml")
    data = yaml.safe_load(path.read_text())
    first = data["object_list"][0]
    assert list(first) == ["test_scene_num", "arm_name", "object_name", "pick_pose", "place_pose"]
    assert first == {**first, "test_scene_num": 1, "arm_name": "right", "object_name": "biscuits"}
    assert set(first["pick_pose"]) == {"position", "orientation"} and set(first["pick_pose"]["orientation"]) == set("xyzw")


def test_the_same_seed_gives_the_same_file_byte_for_byte(tmp_path):
    paths = []
    for run in ("a", "b"):
        proc = subprocess.run([sys.executable, "-m", "workbook", "recognize", "--world", "2", "--seed", "3",
                               "--out", str(tmp_path / run), "--json"], capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
        paths.append(tmp_path / run / "output_2.yaml")
    assert digest(paths[0]) == digest(paths[1])


def test_successive_objects_get_their_own_place_slots():
    box = load_boxes()[0]
    slots = np.array([place_slot(box, k) for k in range(9)])
    assert len({tuple(s) for s in slots}) == 9
    inner = np.array(box.size[:2]) / 2 - box.wall
    assert np.all(np.abs(slots[:, :2] - box.position[:2]) <= inner - 0.05)
    # the first two are opposite corners: as far apart as the grid allows
    gaps = np.linalg.norm(slots[:, None, :2] - slots[None, :, :2], axis=2)
    assert gaps[0, 1] == pytest.approx(gaps.max())
    np.testing.assert_allclose(place_slot(box, 9), slots[0])


def test_an_object_not_on_the_table_is_reported_and_the_rest_written(recognitions, tmp_path):
    spec = load_world(1)  # world 1 holds biscuits, soap, soap2; pick list 3 names eight objects
    requests = plan_requests(recognitions[1], load_pick_list(3), spec.boxes, 1)
    assert sorted(requests["not_found"]) == ["book", "eraser", "glue", "snacks", "sticky_notes"]
    path = write_requests(requests, tmp_path / "output_1.yaml")
    assert [r["object_name"] for r in load_requests(path)] == ["biscuits", "soap2", "soap"]


def test_a_pick_list_naming_an_unknown_object_is_an_error(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text("test_scene_num: 1\nobject_list:\n  - {name: soap, group: red}\n  - {name: teapot, group: red}\n")
    with pytest.raises(WorkbookError, match=r"p\.yaml:4.*teapot"):
        load_pick_list(path, load_catalogue())


@pytest.mark.parametrize("text, where", [
    ("test_scene_num: 1\nobject_list:\n  - {name: soap, group: red\n", ":4"),
    ("test_scene_num: 1\nobject_list:\n  - {name: soap}\n", ":3"),
])
def test_a_malformed_pick_list_names_the_file_and_line(tmp_path, text, where):
    path = tmp_path / "p.yaml"
    path.write_text(text)
    with pytest.raises(WorkbookError) as exc:
        load_pick_list(path)
    assert f"p.yaml{where}" in str(exc.value)


def test_a_malformed_box_file_names_the_file_and_line(tmp_path):
    path = tmp_path / "boxes.yaml"
    path.write_text(textwrap.dedent("""\
        boxes:
          - name: left
            arm: middle
            group: red
            colour: "#ff0000"
            position: [0, 0.7, 0.6]
            size: [0.4, 0.3, 0.2]
        """))
    with pytest.raises(WorkbookError, match=r"boxes\.yaml:3: boxes\[0\]\.arm"):
        load_boxes(path)


def test_an_output_folder_that_cannot_be_written_is_a_clear_error(recognitions, tmp_path):
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("a file where the folder should be")
    spec = load_world(1)
    requests = plan_requests(recognitions[1], load_pick_list(1), spec.boxes, 1)
    with pytest.raises(WorkbookError, match="not_a_folder"):
        write_requests(requests, blocker / "output_1.yaml")
    assert blocker.read_text() == "a file where the folder should be"


def test_the_grader_catches_a_wrong_arm_and_a_far_pick(recognitions, tmp_path):
    spec = load_world(1)
    requests = plan_requests(recognitions[1], load_pick_list(1), spec.boxes, 1)
    requests["object_list"][0]["arm_name"] = "left"
    requests["object_list"][1]["pick_pose"]["position"]["x"] += 0.05
    report = grade(write_requests(requests, tmp_path / "o.yaml"), 1)
    rows = {r["object"]: r for r in report["rows"]}
    assert rows["biscuits"]["arm_correct"] is False
    assert rows["soap"]["pick_error_cm"] > 4.5 and rows["soap"]["strict_pass"] is False
    assert rows["soap"]["original_pass"] is True  # the original's 17 cm would still have passed it
    assert report["summary"]["strict_score"] == pytest.approx(1 / 3)


def test_recognize_cli_json_and_grade_cli(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "workbook", "recognize", "--world", "3", "--out", str(tmp_path),
                           "--json"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert [c["label"] for c in result["clusters"]] == [c["ground_truth"] for c in result["clusters"]]
    assert all(c["confidence"] >= 0.75 for c in result["clusters"]) and result["not_found"] == []   # the margin
    proc = subprocess.run([sys.executable, "-m", "workbook", "grade", str(tmp_path / "output_3.yaml"), "--world", "3",
                           "--json"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["summary"]["strict_score"] == 1.0
    proc = subprocess.run([sys.executable, "-m", "workbook", "grade", str(tmp_path / "nope.yaml"), "--world", "3"],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "nope.yaml: file not found" in proc.stderr


def test_recognize_labels_what_perception_found_as_it_labels_the_cloud():
    # sorting.recognise_tables (several tables) hands recognize() what perception found; the answer must be the cloud's
    with build_scene(2) as scene:
        cloud = frame_to_cloud(Camera.from_scene(scene).render(seed=0))
    from_cloud = recognize(cloud)
    found = perceive(cloud, normals=GridNormals())   # as recognize(cloud) perceives: with the features' normals
    from_found = recognize(found)
    assert from_found.perception is found and from_found.labels == from_cloud.labels and len(found.clusters) == 5
    np.testing.assert_array_equal(from_found.confidence, from_cloud.confidence)
    np.testing.assert_array_equal(from_found.novelty, from_cloud.novelty)
    np.testing.assert_array_equal(from_found.centroids, from_cloud.centroids)
    with pytest.raises(WorkbookError, match="params"):
        recognize(found, params=PerceptionParams())


def test_the_default_classifier_is_loaded_again_when_its_files_change(tmp_path, monkeypatch):
    for f in (DEFAULT_MODEL, card_path(DEFAULT_MODEL), novelty_path(DEFAULT_MODEL)):
        shutil.copy(f, tmp_path / f.name)
    model = tmp_path / DEFAULT_MODEL.name
    monkeypatch.setattr(recognition, "DEFAULT_MODEL", model)
    first = default_classifier()
    assert default_classifier() is first                       # loaded once while the files stay the same
    # a notebook retrains it: another pipeline and reference views, written over the same files
    rng = np.random.default_rng(5)
    config = FeatureConfig()
    X, y = rng.random((80, config.size)), np.arange(80) % len(first.classes)
    pipeline = make_model("linear", 1.0).fit(X, y)
    card = {k: v for k, v in first.card.items() if k not in ("binding", "novelty")}
    save_model(model, pipeline, card, fit_novelty(X, y, config))
    retrained = default_classifier()
    assert retrained is not first and retrained.novelty.threshold != first.novelty.threshold
    np.testing.assert_array_equal(retrained.pipeline.decision_function(X), pipeline.decision_function(X))
    assert not np.array_equal(first.pipeline.decision_function(X), pipeline.decision_function(X))
    # the card alone changes (a note added by hand; it still belongs to the model): loaded again too
    card_path(model).write_text(json.dumps({**json.loads(card_path(model).read_text()), "note": "checked"}))
    assert default_classifier().card["note"] == "checked"


def test_a_loaded_classifier_keeps_its_card_as_the_plain_json_on_disk():
    classifier = load_model(DEFAULT_MODEL)
    assert classifier.card == json.loads(card_path(DEFAULT_MODEL).read_text())   # no arrays put into it
    assert classifier.classes == tuple(classifier.card["classes"])
    assert classifier.novelty.threshold == classifier.card["novelty"]["threshold"]
    # 100 views of each class and a partial view of each (see training.partial_views)
    assert classifier.novelty.reference.shape == (2 * 100 * len(classifier.classes), 3 * FeatureConfig().colour_bins)
    moved = classifier.with_threshold(0.0)
    assert moved.novelty.threshold == 0.0 and classifier.novelty.threshold == classifier.card["novelty"]["threshold"]


def test_a_two_class_classifier_labels_every_cluster():
    """With two classes the SVM gives one decision value per row, shape (K,):
    each of K clusters must still get its own label (a catalogue of two
    imported objects met this: three clusters came back as one)."""
    from workbook.learning import Classifier
    rng = np.random.default_rng(0)
    X = np.vstack([rng.normal(0.0, 0.1, (20, 4)), rng.normal(1.0, 0.1, (20, 4))])
    y = np.repeat([0, 1], 20)
    pipeline = make_model("linear", 1.0).fit(X, y)
    classifier = Classifier(pipeline, ("hammer", "coke_can"))
    rows = np.array([[0.0] * 4, [1.0] * 4, [0.05] * 4])
    labels, margin, novelty = classifier.label_features(rows)
    assert labels == ["hammer", "coke_can", "hammer"]
    values = pipeline.decision_function(rows)            # > 0 for coke_can: the margin is its size, for the winner
    np.testing.assert_allclose(margin, np.abs(values))
    assert np.all(margin > 0) and np.all(np.isnan(novelty))


# --- the margin (issue 31, Build 6) ------------------------------------------------------------

def test_the_margin_is_the_winners_smallest_decision_value_against_each_rival():
    """An SVC of n classes is n(n-1)/2 binary SVMs, one per pair; each is
    trained here on its own, and the margin must be the smallest of the
    winner's decision values against the others (sign turned so that > 0
    favours the winner)."""
    from workbook.learning import svm_margins
    rng = np.random.default_rng(1)
    centres = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 1.8], [1.0, -1.8]])
    X = np.vstack([c + rng.normal(0, 0.6, (40, 2)) for c in centres])
    y = np.repeat(np.arange(4), 40)
    from sklearn.svm import SVC
    svm = SVC(kernel="linear", C=1.0).fit(X, y)
    rows = rng.uniform(-1, 3, (200, 2))
    winner, margin = svm_margins(svm, rows)
    np.testing.assert_array_equal(winner, svm.predict(rows))
    against = np.full((len(rows), 4, 4), np.inf)
    for a in range(4):
        for b in range(a + 1, 4):
            pair = SVC(kernel="linear", C=1.0).fit(X[(y == a) | (y == b)], y[(y == a) | (y == b)])
            d = pair.decision_function(rows)             # > 0 for b
            against[:, b, a], against[:, a, b] = d, -d
    np.testing.assert_allclose(margin, against[np.arange(len(rows)), winner].min(axis=1), atol=1e-4)
    assert (margin < 0.5).any() and (margin > 1).any()    # rows near a boundary and rows beyond the margin


def test_correct_labels_of_worlds_1_to_3_have_margins_clearly_above_wrong_ones(recognitions):
    """Every cluster of worlds 1-3 is labelled right, so the wrong labels
    come from pieces of those same clusters: for 20 seeds, each cluster cut
    by a vertical plane of random direction to 10-40% of its points, as a
    neighbour hiding most of it would leave it (learning.partial_views).
    Measured (the model of capture version 9): whole clusters 0.923 to
    1.127; of the 320 pieces 39 called unknown and 34 of the other 281
    labelled wrong, median margin 0.60 (the right ones' 0.94), 27 of them
    below every whole cluster's; under 0.5, 16 of 36 pieces wrong; at 0.75
    or more, 15 of 214."""
    from workbook.learning import partial_views
    classifier = default_classifier()
    whole, pieces = [], []
    for world, rec in recognitions.items():
        with build_scene(world) as scene:
            cloud = frame_to_cloud(Camera.from_scene(scene).render(seed=0))
        truth = [m.object for m in match_clusters(rec.perception, cloud)]
        assert rec.labels == truth
        whole.extend(rec.confidence)
        for seed in range(20):
            keep = partial_views(rec.perception.clusters, seed, (0.1, 0.4))
            labels, margin, _ = classifier.label([c.select(k) for c, k in zip(rec.perception.clusters, keep)])
            pieces.extend((label == t, m) for label, t, m in zip(labels, truth, margin)
                          if label != UNKNOWN)
    whole = np.array(whole)
    right = np.array([m for ok, m in pieces if ok])
    wrong = np.array([m for ok, m in pieces if not ok])
    assert whole.min() >= 0.75 and len(wrong) >= 10
    assert np.median(wrong) <= np.median(right) - 0.25
    assert np.mean(wrong < whole.min()) >= 2 / 3
    low, high = np.r_[right, wrong] < 0.5, np.r_[right, wrong] >= 0.75
    is_wrong = np.r_[np.zeros(len(right), bool), np.ones(len(wrong), bool)]
    assert is_wrong[low].mean() >= 0.3 and is_wrong[high].mean() <= 0.1
    assert is_wrong[low].mean() >= 4 * is_wrong[high].mean()


# --- fragments (issue 16, Build 2) ----------------------------------------------------------

# A close clutter scene (0.6 cm apart) in which segmentation cuts the book into one large cluster and two or
# three small ones, some of them labelled book (seed 0: 232 + 32 + 25 + 18 points with the edge-aware
# comparator; 263 + 25 + 18 with Euclidean clustering on the image grid).
FRAGMENTING_BOOK = textwrap.dedent("""\
    name: fragmenting_book
    test_scene_num: 3
    objects:
      - {name: sticky_notes, pose: [0.5021, -0.2954, 0.61, 1.1258]}
      - {name: soap, pose: [0.6925, -0.1126, 0.61, -2.0762]}
      - {name: soap2, pose: [0.5979, 0.2811, 0.61, 0.5092]}
      - {name: snacks, pose: [0.7485, 0.2397, 0.61, -0.0677]}
      - {name: glue, pose: [0.6364, -0.0276, 0.61, -0.99]}
      - {name: eraser, pose: [0.4914, 0.3133, 0.64, 1.2617, -1.5708, 0.95]}
      - {name: book, pose: [0.4583, -0.0575, 0.61, -2.2758]}
      - {name: biscuits, pose: [0.6467, 0.0671, 0.61, 3.0018]}
    """)


@pytest.fixture(scope="module")
def fragmenting_book(tmp_path_factory):
    path = tmp_path_factory.mktemp("book") / "book.yaml"
    path.write_text(FRAGMENTING_BOOK)
    with build_scene(path) as scene:
        cloud = frame_to_cloud(Camera.from_scene(scene).render(seed=0))
    return path, cloud


def test_a_fragmenting_book_is_one_object_and_its_pick_pose_is_the_books(fragmenting_book, tmp_path):
    path, cloud = fragmenting_book
    raw = recognize(cloud, fragments=None)
    pieces = [(len(c), label) for c, m, label in zip(raw.perception.clusters, match_clusters(raw.perception, cloud),
                                                      raw.labels) if m.object == "book"]
    print("the book's clusters, segmentation alone:", pieces)
    assert len(pieces) >= 3 and sum(label == "book" for _, label in pieces) >= 2   # the failure: two books
    rec = recognize(cloud)
    matches = match_clusters(rec.perception, cloud)
    books = [i for i, m in enumerate(matches) if m.object == "book"]
    print("after:", [(len(rec.perception.clusters[i]), rec.labels[i], matches[i].centroid_error) for i in books],
          rec.fragments)
    assert len(books) == 1 and rec.labels[books[0]] == "book" and rec.labels.count("book") == 1
    assert len(rec.fragments) == len(pieces) - 1 and all(f["fate"] == "joined" for f in rec.fragments)
    assert len(rec.perception.clusters[books[0]]) == sum(n for n, _ in pieces)          # every piece joined it
    assert matches[books[0]].centroid_error < 0.01
    pick = tmp_path / "pick.yaml"
    pick.write_text("test_scene_num: 3\nobject_list:\n  - {name: book, group: red}\n  - {name: book, group: red}\n")
    spec = load_world(path)
    requests = plan_requests(rec, load_pick_list(pick), spec.boxes, 3)
    # one book on the table, asked for twice: its pieces do not answer the second request, it is not found
    assert len(requests["object_list"]) == 1 and requests["not_found"] == ["book"]
    before = plan_requests(raw, load_pick_list(pick), spec.boxes, 3)
    assert len(before["object_list"]) == 2      # segmentation alone: a piece of the book would have answered it
    report = grade(write_requests(requests, tmp_path / "output_3.yaml"), path, pick_list=pick)
    book = report["rows"][0]
    print("book's pick pose off by", book["pick_error_cm"], "cm")
    assert book["strict_pass"] and book["pick_error_cm"] <= 2.0 and not report["rows"][1]["requested"]


def test_a_fragment_with_another_objects_name_is_dropped_and_a_small_object_kept(fragmenting_book):
    _, cloud = fragmenting_book
    raw = recognize(cloud, fragments=None)
    clusters = raw.perception.clusters
    big = max((i for i, m in enumerate(match_clusters(raw.perception, cloud)) if m.object == "book"),
              key=lambda i: len(clusters[i]))
    small = [i for i, m in enumerate(match_clusters(raw.perception, cloud)) if m.object == "book" and i != big]
    labels = list(raw.labels)
    for i in small:
        labels[i] = "snacks"            # a piece of the book taken for another object (issue 16, kind 3)
    root, fate = find_fragments(clusters, labels, UNKNOWN)
    assert all(fate[i] == DROPPED and root[i] == big for i in small) and fate[big] is None
    assert sum(f is not None for f in fate) == len(small)     # nothing else is anybody's fragment
    # the same pieces, were they large enough to be an object of their own, are kept: a small object half
    # hidden beside a larger one is still itself
    root, fate = find_fragments(clusters, labels, UNKNOWN, FragmentRule(min_points=min(len(clusters[i]) for i in small)))
    assert all(fate[i] is None and root[i] == i for i in small)
    # a piece farther than the gap is nobody's fragment
    root, fate = find_fragments(clusters, labels, UNKNOWN, FragmentRule(gap=0.002))
    assert all(f is None for f in fate)


# Two soaps side by side, 1 cm apart (the catalogue turns a soap by -1.05 rad; the world turns it back).
TWO_SOAPS = textwrap.dedent("""\
    name: two_soaps
    test_scene_num: 1
    objects:
      - {name: soap, pose: [0.55, 0.0, 0.61, 1.05]}
      - {name: soap#2, pose: [0.55, 0.075, 0.61, 1.05]}
      - {name: biscuits, pose: [0.6, -0.25, 0.61, 0]}
    """)


def test_a_second_soap_partly_hidden_stays_a_second_object_and_a_small_piece_of_it_joins(tmp_path):
    path = tmp_path / "two_soaps.yaml"
    path.write_text(TWO_SOAPS)
    with build_scene(path) as scene:
        cloud = frame_to_cloud(Camera.from_scene(scene).render(seed=0))
    raw = recognize(cloud, fragments=None)
    matches = match_clusters(raw.perception, cloud)
    clusters = raw.perception.clusters
    first = max((i for i, m in enumerate(matches) if m.object == "soap"), key=lambda i: len(clusters[i]))
    second = max((i for i, m in enumerate(matches) if m.object == "soap#2"), key=lambda i: len(clusters[i]))
    assert raw.labels[first] == raw.labels[second] == "soap"
    rule = FragmentRule()
    # The second soap mostly hidden: only its points nearest the first soap are seen, fewer than a quarter of
    # the first soap's (so by size alone it could be a fragment of it) but enough to be an object.
    keep = int(rule.share * len(clusters[first])) - 1
    assert keep >= rule.min_points
    for k in (keep, rule.min_points - 1):
        near_first = np.argsort(clusters[second].points[:, 1])[:k]      # the side facing the first soap (y smaller)
        pieces = [clusters[first], clusters[second].select(np.sort(near_first))]
        root, fate = find_fragments(pieces, ["soap", "soap"], UNKNOWN, rule)
        print(f"the second soap with {k} of its points next to the first's {len(clusters[first])}: {fate}")
        if k >= rule.min_points:
            assert fate == [None, None], "a second soap, partly hidden, was joined to the first"
        else:
            assert fate == [None, JOINED] and root[1] == 0   # a piece too small to be a soap of its own


def test_a_plain_world_has_no_fragments(recognitions):
    for world, count in ((1, 3), (2, 5), (3, 8)):
        assert recognitions[world].fragments == [] and len(recognitions[world].labels) == count


def test_recognize_reports_the_fragments_it_joined(fragmenting_book, tmp_path):
    path, _ = fragmenting_book
    proc = subprocess.run([sys.executable, "-m", "workbook", "recognize", "--world", str(path), "--out", str(tmp_path),
                           "--json"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert result["fragments"] and all(f["fate"] == "joined" for f in result["fragments"])
    assert [c["label"] for c in result["clusters"]].count("book") == 1
    assert [c["ground_truth"] for c in result["clusters"]].count("book") == 1
