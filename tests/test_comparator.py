"""The edge-aware comparator (workbook/perception/_comparator.py) on scenes that show what
it is for: two boxes 5 mm apart, which Euclidean clustering merges, and
single objects with printed texture and box edges, which it must not cut."""

import types
import warnings

import numpy as np
import pybullet as pb
import pytest
import yaml

from workbook import quick
from workbook.sim import Camera, frame_to_cloud, build_scene
from workbook.geometry import Cloud
from workbook.perception import (euclidean_clusters, merges_and_fragments, filter_sizes, Comparator, kdtree_segments, lab_colours,
    organised_segments, PerceptionParams, match_clusters, perceive)
from workbook.base import WorkbookError


def pair_scene(tmp_path, a, b, gap, along=(0.0, 1.0), centre=(0.6, 0.0), yaws=(0.0, 0.0)):
    """Objects `a` and `b` on the main table, `b` moved along `along` until
    PyBullet measures `gap` metres between them; returns (scene, the gap)."""
    offset = 0.15 * np.array(along)
    world = {"name": "pair", "test_scene_num": 1, "objects": [
        {"name": a, "pose": [float(centre[0] - offset[0]), float(centre[1] - offset[1]), 0.61, yaws[0]]},
        {"name": b, "pose": [float(centre[0] + offset[0]), float(centre[1] + offset[1]), 0.61, yaws[1]]}]}
    path = tmp_path / "pair.yaml"
    path.write_text(yaml.safe_dump(world))
    scene = build_scene(path)
    body_a, body_b = scene.bodies[a], scene.bodies[b]
    direction = np.array([along[0], along[1], 0.0])

    def measured():
        return min(c[8] for c in pb.getClosestPoints(body_a, body_b, 0.5, physicsClientId=scene.client))
    for _ in range(6):   # a fixed number of corrections (the gap is linear in the shift for facing boxes)
        position, quaternion = pb.getBasePositionAndOrientation(body_b, physicsClientId=scene.client)
        pb.resetBasePositionAndOrientation(body_b, np.array(position) + direction * (gap - measured()),
                                           quaternion, physicsClientId=scene.client)
    return scene, measured()


def camera_cloud(scene):
    return frame_to_cloud(Camera.from_scene(scene).render(seed=0))


@pytest.fixture(scope="module")
def boxes_5mm_apart(tmp_path_factory):
    """soap and soap2 (one palette: colour alone cannot tell them apart) side
    by side, 5 mm apart, seen by the robot's camera."""
    scene, gap = pair_scene(tmp_path_factory.mktemp("pair"), "soap", "soap2", 0.005)
    with scene:
        return camera_cloud(scene), gap


def test_two_boxes_5_mm_apart_are_one_euclidean_cluster_and_two_segments(boxes_5mm_apart):
    cloud, gap = boxes_5mm_apart
    assert gap == pytest.approx(0.005, abs=0.0002)
    for method in ("grid", "euclidean"):
        merged = match_clusters(perceive(cloud, PerceptionParams(cluster_method=method)), cloud)
        assert len(merged) == 1 and merged[0].purity < 0.8, method      # both boxes in one cluster
    result = perceive(cloud)                                             # the default: the comparator
    assert result.params.cluster_method == "segment"
    found = match_clusters(result, cloud)
    assert sorted(m.object for m in found) == ["soap", "soap2"]
    assert min(m.purity for m in found) > 0.99
    assert max(m.centroid_error for m in found) <= 0.006


@pytest.mark.parametrize("a, b", [("soap", "eraser"), ("glue", "sticky_notes")])
def test_two_objects_touching_are_two_segments_where_their_colours_meet(tmp_path, a, b):
    """Two objects of different colours 1 mm apart (a slit narrower than the
    pixels are apart, 3 mm): the gap and step tests cut most pairs across
    the contact but let a few through, which made one segment; the seam test
    (Comparator.seams) cuts those few where the colour changes, so each
    object is its own cluster again, nearly pure, centroid within 6 mm."""
    scene, gap = pair_scene(tmp_path, a, b, 0.001)
    with scene:
        cloud = camera_cloud(scene)
    assert gap == pytest.approx(0.001, abs=0.0003)
    merged = match_clusters(perceive(cloud, PerceptionParams().with_(segment_seam_pairs=0)), cloud)   # no seam test
    assert len(merged) == 1 and merged[0].purity < 0.8
    result = perceive(cloud)
    assert result.params.segment.seam_pairs == Comparator.seam_pairs > 0
    found = match_clusters(result, cloud)
    assert sorted(m.object for m in found) == sorted([a, b])
    assert min(m.purity for m in found) > 0.98 and max(m.centroid_error for m in found) <= 0.006


def off_the_grid(cloud):
    """The same points with no pixels (as read from a file, or fused): not organised."""
    return Cloud(cloud.points, cloud.colors, cloud.labels, names=list(cloud.names), viewpoint=cloud.viewpoint)


def big_segments(labels, cloud, size):
    """name -> purity of each segment of at least `size` points (its majority object's share)."""
    out = []
    for k in np.flatnonzero(np.bincount(labels[labels >= 0]) >= size):
        truth = cloud.labels[labels == k]
        best = np.bincount(truth[truth >= 0]).argmax()
        out.append((cloud.names[best], float(np.mean(truth == best))))
    return sorted(out)


def test_the_k_d_tree_version_separates_boxes_5_mm_apart_in_a_cloud_off_the_grid(boxes_5mm_apart):
    """The two soaps' raw points with no image grid (a fused map's): Euclidean
    clustering (k-d tree, 1.25 cm) finds one cluster, the comparator with
    each point's nearest points as its neighbours two, each over 99% pure."""
    cloud, _ = boxes_5mm_apart
    objects = off_the_grid(cloud.select(cloud.labels >= 0))   # the objects' points (the table is not the question)
    euclid = big_segments(euclidean_clusters(objects.points, 0.0125, 40), objects, 40)
    assert len(euclid) == 1 and euclid[0][1] < 0.8
    segments = big_segments(filter_sizes(kdtree_segments(objects), 40, len(objects)), objects, 40)
    assert [name for name, _ in segments] == ["soap", "soap2"]
    assert min(purity for _, purity in segments) > 0.99


@pytest.fixture(scope="module")
def biscuits_and_snacks_5mm_apart(tmp_path_factory):
    scene, gap = pair_scene(tmp_path_factory.mktemp("pair"), "biscuits", "snacks", 0.005)
    with scene:
        return camera_cloud(scene), gap


def test_the_pipeline_on_a_cloud_off_the_grid_separates_boxes_5_mm_apart_after_the_voxel_grid(
        biscuits_and_snacks_5mm_apart):
    """A cloud with no image grid is clustered after the voxel grid (7.5 mm
    cubes): Euclidean clustering merges biscuits and snacks 5 mm apart, the
    comparator's k-d tree version (the default method there) splits them."""
    cloud, gap = biscuits_and_snacks_5mm_apart
    assert gap == pytest.approx(0.005, abs=0.0005)
    flat = off_the_grid(cloud)
    merged = match_clusters(perceive(flat, PerceptionParams(cluster_method="euclidean")), flat)
    assert len(merged) == 1 and merged[0].purity < 0.8
    found = match_clusters(perceive(flat), flat)
    assert sorted(m.object for m in found) == ["biscuits", "snacks"]
    assert min(m.purity for m in found) > 0.99 and max(m.centroid_error for m in found) <= 0.006


@pytest.mark.parametrize("name, yaw", [("biscuits", 0.3), ("sticky_notes", 0.8), ("snacks", 2.4), ("book", 0.2),
                                       ("glue", 0.0), ("eraser", 0.8)])
def test_an_object_with_printed_texture_and_box_edges_is_one_segment(tmp_path, name, yaw):
    """Each object turned so that the camera sees its top and two sides (box
    faces meeting at 90 degrees, the catalogue's stripes, checks and labels
    on them): one segment holds nearly all its points, and the pipeline
    finds one cluster."""
    world = {"name": "one", "test_scene_num": 1, "objects": [{"name": name, "pose": [0.6, 0.0, 0.61, yaw]}]}
    (tmp_path / "one.yaml").write_text(yaml.safe_dump(world))
    with build_scene(tmp_path / "one.yaml") as scene:
        cloud = camera_cloud(scene)
    kept = {}
    for method in ("segment", "grid"):
        result = perceive(cloud, PerceptionParams(cluster_method=method))
        assert [m.object for m in match_clusters(result, cloud)] == [name], method
        on_object = result.objects.labels == cloud.names.index(name)
        kept[method] = np.mean(result.labels[on_object] == 0)
    print(name, {k: round(float(v), 4) for k, v in kept.items()})
    assert kept["segment"] >= 0.98                      # nearly every point of the object in its one cluster,
    assert kept["segment"] >= kept["grid"] - 0.005      # and as many as Euclidean clustering keeps


def test_world_3_off_the_grid_keeps_its_eight_pure_clusters_with_the_k_d_tree_version(world3):
    """tests/test_perception.py checks worlds 1-3 on the camera's cloud with
    every method; here world 3's cloud without its image grid (the k-d tree
    outlier filter, the voxel grid, then the comparator's k-d tree version)."""
    _, _, cloud = world3
    flat = off_the_grid(cloud)
    matches = match_clusters(perceive(flat), flat)
    assert len(matches) == 8 and len({m.object for m in matches}) == 8
    assert min(m.purity for m in matches) > 0.99 and max(m.centroid_error for m in matches) <= 0.006


def test_lab_colours_of_known_colours():
    lab = lab_colours(np.array([[1.0, 1.0, 1.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]))
    np.testing.assert_allclose(lab[0], [100.0, 0.0, 0.0], atol=0.05)
    np.testing.assert_allclose(lab[1], [0.0, 0.0, 0.0], atol=0.05)
    np.testing.assert_allclose(lab[2], [53.24, 80.09, 67.20], atol=0.1)   # sRGB red, D65


@pytest.mark.parametrize("change, field", [({"gap": 0.0}, "segment_gap"), ({"step": -1.0}, "segment_step"),
                                           ({"colour": 0.0}, "segment_colour"),
                                           ({"min_points": 0}, "segment_min_points"),
                                           ({"seam_pairs": -1}, "segment_seam_pairs"),
                                           ({"tolerance": 0.0}, "segment_tolerance")])
def test_bad_thresholds_name_their_field(change, field):
    with pytest.raises(WorkbookError) as err:
        Comparator(**change).validate()
    assert err.value.field == field
    if field != "segment_tolerance":
        with pytest.raises(WorkbookError) as err:
            PerceptionParams().with_(**{field: change.popitem()[1]})
        assert err.value.field == field


def test_the_comparator_on_a_cloud_of_no_points_is_empty(boxes_5mm_apart):
    cloud, _ = boxes_5mm_apart
    assert organised_segments(cloud.select(np.zeros(0, dtype=int))).shape == (0,)


def test_on_seeded_clutter_the_comparator_merges_and_fragments_no_more_than_euclidean_clustering():
    """Scenes of the project's clutter series 0 (workbook.jobs: 3 to 8
    objects 2.5 cm apart, a quarter lying on a side, nearer ones hiding
    farther ones): over them, the comparator merges no more objects than grid
    clustering and fragments no more of them."""
    from workbook.learning import chunk_scene
    from workbook.world import load_catalogue
    from workbook.jobs import fill_clutter
    catalogue = load_catalogue(None)
    totals = {"segment": np.zeros(2, dtype=int), "grid": np.zeros(2, dtype=int)}
    for index in range(4 if quick() else 12):
        with chunk_scene(None) as scene:
            _, rng = fill_clutter(scene, catalogue, index, 0)
            cloud = frame_to_cloud(Camera.from_scene(scene).render(seed=int(rng.integers(2**31))))
        for method in totals:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                result = perceive(cloud, PerceptionParams(cluster_method=method))
            totals[method] += merges_and_fragments(result, cloud)
    print({k: v.tolist() for k, v in totals.items()})
    assert totals["segment"][0] <= totals["grid"][0] and totals["segment"][1] <= totals["grid"][1]


@pytest.mark.parametrize("name", ["book", "snacks"])
def test_floating_capture_views_are_the_same_clusters_with_the_comparator(name):
    """Floating capture views (voxel grid first, so the k-d tree version)
    perceived with the comparator keep the clusters grid clustering keeps
    (the capture itself uses grid clustering: capture.CAPTURE_PARAMS), in 9
    of the first 10 views at least: with the features' normals (each cube's
    first raw point's) the comparator cut these two into fragments; it makes
    its own from the cloud's points. (About 2% of views differ where a sharp
    edge is cut; book's view 0 is one.)"""
    from workbook.learning import CaptureConfig, capture_scene, capture_view
    from workbook.world import load_catalogue
    catalogue = load_catalogue(None)
    config = CaptureConfig(mode="floating").validate()
    same = []
    with capture_scene(None, "floating") as scene:
        for view in range(10):
            words = [0, catalogue.names.index(name), view]
            euclid = capture_view(scene, catalogue[name], config, words, PerceptionParams(cluster_method="grid"))
            ours = capture_view(scene, catalogue[name], config, words, PerceptionParams())   # the comparator
            same.append(np.array_equal(ours["points"], euclid["points"]))
    print(name, same)
    assert sum(same) >= 9


class _Labelled:
    """A cluster or a cloud as merges_and_fragments reads it: ground-truth labels per point."""

    def __init__(self, labels, names=("a", "b", "c")):
        self.labels, self.names = np.asarray(labels), list(names)

    def __len__(self):
        return len(self.labels)


def test_merges_and_fragments_counts_from_the_ground_truth():
    a, b, c = 0, 1, 2
    cloud = _Labelled([a] * 400 + [b] * 400 + [c] * 100 + [-1] * 50)
    result = types.SimpleNamespace(clusters=[
        _Labelled([a] * 180 + [b] * 20),      # a with a tenth of b: one merge
        _Labelled([a] * 200),                  # a again: a is fragmented
        _Labelled([b] * 380 + [a] * 10),       # b with a sliver of a (under 10%): no merge
        _Labelled([c] * 50), _Labelled([c] * 50),   # c split, but under min_points visible: not counted
        _Labelled([-1] * 50),                  # table only: ignored
    ])
    assert merges_and_fragments(result, cloud) == (1, 1)
    assert merges_and_fragments(result, cloud, min_points=100) == (1, 2)
    assert merges_and_fragments(result, cloud, share=0.02) == (2, 1)   # the sliver of a now counts as a merge
