"""The notebooks' claims, checked here rather than in the learner's cells.

A lesson prints what it finds ("58 objects, 55 right"); the check that the
finding holds, once an `assert` in the cell, lives in CLAIMS below: each
claim names a line of the cell after which it holds and a Python expression
over the notebook's variables at that point. tests/test_notebook_execution.py
runs the notebook once under nbclient (`instrument`, `collect`), with, in memory only,
one cell inserted after each such cell that evaluates its claims, and one at
the end that reports them and drives every slider (tests/test_sliders.py).
Nothing of this reaches the committed notebook or the learner.

Why nbclient and not testbook: testbook starts its own kernel and runs the
notebook again, and each notebook may run only once per mode (CI time);
inserted cells read the variables at the point where the prose states them,
even where a later cell reuses the name.

tests/test_notebook_execution.py runs each notebook and checks its claims
(`collect`): in full mode in `make test-full`, as a learner's Run All; by hand
with WORKBOOK_QUICK=1, in quick mode. This file holds the claims and the
checks that need no run (`make test`): no assert in a learner's cell, quick
mode chosen in the setup cell only, every claim naming a notebook. Every
claim holds in both modes or says which (`mode`); none is quick-only, so the
full-mode run checks each one. `make test` runs each notebook in quick mode
in the browser (tests/test_lab.py)."""
import json
import re
from dataclasses import dataclass
from pathlib import Path

import pytest

from test_sliders import DRIVE, RECORD, check_sliders

NOTEBOOKS = sorted((Path(__file__).resolve().parent.parent / "notebooks").glob("*.ipynb"))
INSERTED = "# inserted by tests/test_notebook_claims.py"
REPORT = "__WB_REPORT__"


@dataclass(frozen=True)
class Claim:
    after: str           # a line (stripped) of the one code cell after which the claim holds
    check: str           # a Python expression over the notebook's variables there
    says: str = ""       # what the notebook says, where the expression alone does not
    mode: str = "both"   # "quick", "full" or "both"


@dataclass(frozen=True)
class Experiment:
    """A change the prose invites a learner to make to one cell: the cell is
    run again with `old` replaced by `new` (in a copy of the notebook's
    variables, so later cells and claims see the notebook's own values), and
    must run through and print `shows`."""
    after: str
    old: str
    new: str
    shows: str

    @property
    def check(self):
        return f"the cell with {self.new!r} for {self.old!r} prints {self.shows!r}"

    says = ""
    mode = "both"


EXPERIMENTS = {
    "01_scene_and_camera": [Experiment("ratio = len(cloud) / len(small)", "Intrinsics(320, 240, 1.5)",
                                       "Intrinsics(160, 120, 1.5)", "160x120:")],
    "05_features": [Experiment('colour_bins = SIZES["colour_bins"]   # try others: [2, 4, 8, 16, 32]',
                               'SIZES["colour_bins"]', "[2, 4, 8, 16, 32]", "lowest")],
    "07_recognition": [Experiment("records = run_clutter(scenes, seed=0)", "scenes = 50", "scenes = 10",
                                  "at least 50% visible")],
}

CLAIMS = {
    "01_scene_and_camera": [
        Claim('scene = build_scene(3)',
              'len(scene.bodies) == 8'),
        Claim('scene = build_scene(3)',
              'all((np.linalg.norm(settled[p.name] - p.position) < 0.01 for p in scene.world.objects))'),
        Claim('def loop_depth_to_points(depth, K):',
              'np.allclose(by_loop, vectorised)'),
        Claim('print("camera position (m):", np.round(T[:3, 3], 3))',
              'np.allclose(cloud.points, apply(T, points_camera))'),
        Claim('counts = cloud.label_counts()',
              'len(counts) == 8 and min(counts.values()) > 100'),
        Claim('counts = cloud.label_counts()',
              "counts['glue'] == min(counts.values())"),
        Claim('counts = cloud.label_counts()',
              'all((np.median(cloud.of_object(n).points[:, 2]) > table_top for n in counts))'),
        Claim("T = frame.world_from_camera   # the soap's depth: its points' distance along the camera's z axis",
              '0.001 < sigma(table_distance) < 0.003 and sigma(4.0) > 0.01',
              "'about 2 mm at the table, centimetres across the room'"),
        Claim('speckle = cloud.labels == NOISE',
              '0.005 < speckle.mean() < 0.03 and (clean.labels == NOISE).sum() == 0'),
        Claim('ratio = len(cloud) / len(small)',
              '3.5 < ratio < 4.5'),
        Claim('from pathlib import Path',
              'len(back) == near_table.sum()'),
    ],
    "02_filtering": [
        Claim('p = cloud.points',
              'len(mine) == len(box)'),
        Claim('p = cloud.points',
              '0.15 < len(box) / len(cloud) < 0.35'),
        Claim('leaf = params.leaf',
              'abs(len(centroids) - len(down)) <= 0.001 * len(down)'),
        Claim('k, alpha = params.outlier_k, params.outlier_std',
              'abs(int(keep.sum()) - len(clean)) <= 0.002 * len(down)'),
        Claim('before, after = np.sum(down.labels == NOISE), np.sum(clean.labels == NOISE)',
              'after < 0.5 * before'),
        Claim('ours = perceive(cloud, params)',
              'len(ours.clusters) == 8 and found[0] == found[1]'),
        Claim('ours = perceive(cloud, params)',
              "given['theirs'] == len(cloud) and given['ours'] < len(cloud) / 10"),
        Claim('box = (params.pass_x, params.pass_y, params.pass_z)',
              'mine.sum() == len(by_grid)'),
        Claim('box = (params.pass_x, params.pass_y, params.pass_z)',
              'np.sum(by_grid.labels == NOISE) <= 0.05 * np.sum(objects.labels == NOISE)'),
        Claim('sizes = [len(filter_stages(leaf=l)[0][2]) for l in leaves]',
              'sizes == sorted(sizes, reverse=True)',
              'bigger cubes, fewer points'),
        Claim('sizes = [len(filter_stages(leaf=l)[0][2]) for l in leaves]',
              'kept(leaf=0.02)[0] < 0.25 * objects and kept(leaf=0.02)[2] < 50'),
        Claim('sizes = [len(filter_stages(leaf=l)[0][2]) for l in leaves]',
              'kept(std_ratio=0.2)[0] < objects'),
        Claim('sizes = [len(filter_stages(leaf=l)[0][2]) for l in leaves]',
              'kept(z_low=0.65)[1] == 0 and kept(z_low=0.65)[0] < objects'),
    ],
    "03_ransac": [
        Claim('runs = {}',
              'all(abs(-m[3] / m[2] - table_height) < 0.005 and np.degrees(np.arccos(m[2])) < 1.0 for m, _ in runs.values())',
              'each of the three finds the table within 5 mm and 1 degree'),
        Claim('runs["loop"] = workbook.perception.fit_plane_ransac(top.points, params.ransac_distance, iterations=100, seed=0)',
              'max(counts) - min(counts) < 0.02 * len(top)'),
        Claim('objects, table = found.outliers, found.inliers',
              'np.mean(objects.labels >= 0) > 0.9 and np.mean(objects.labels == BACKGROUND) < 0.01'),
        Claim('objects, table = found.outliers, found.inliers',
              '0.6 < len(table) / len(top) < 0.8',
              "'about 70% of the points are table', above"),
        Claim('distances = SIZES["distances"]',
              'left_over[0.002] > left_over[0.05]',
              'a thin plane leaves table behind, a thick one eats objects'),
        Claim('distances = SIZES["distances"]',
              'left[0.05] == 0 < left[params.ransac_distance]'),
        Claim('distances = SIZES["distances"]',
              '0 < np.sum(tilts < 1) < 20'),
    ],
    "04_clustering": [
        Claim('clusters_at = {}', 'clusters_at[1] == 8', 'DBSCAN with min_points 1 finds the 8 objects'),
        Claim('found_by = {}', 'all(len(set(found)) == 8 for found in found_by.values())',
              'each of the four methods finds all 8 objects'),
        Claim('query = points[0]',
              'np.array_equal(near_brute, near_tree)'),
        Claim('def brute_force_neighbour_counts(points, r, block=500):',
              'np.array_equal(brute, with_tree)'),
        Claim('pairs = {(a, b) for a, b in zip(mine, package)}',
              'len(pairs) == len(set(mine)) == len(set(package))'),
        Claim('pairs = {(a, b) for a, b in zip(mine, package)}',
              'package.max() + 1 == 8'),
        Claim('leaves, tolerances = SIZES["leaves"], SIZES["tolerances"]',
              'counts[leaves.index(params.leaf), tolerances.index(params.cluster_tolerance)] == 8'),
        Claim('leaves, tolerances = SIZES["leaves"], SIZES["tolerances"]',
              'counts[:, -1].max() < 8',
              'a very large tolerance merges objects'),
        Claim('def count(**kwargs):',
              'count() == 8 and count(tolerance=0.06) < 8'),
        Claim('def two_boxes(a, b, gap, folder):',
              "counts['grid'] == counts['euclidean'] == counts['dbscan'] == 1 and counts['segment'] == 2"),
        Claim('work = perception.remove_table(perception.crop_box(perception.start(pair, params.box), params.box),',
              'np.array_equal(mine, package)'),
        Claim('graph = coo_matrix((np.ones(mine.sum()), (i[mine], j[mine])), shape=(len(raw), len(raw)))',
              'np.sum(mine & across) == 0 and np.sum(big >= comparator.min_points) == 2'),
        Claim('graph = coo_matrix((np.ones(mine.sum()), (i[mine], j[mine])), shape=(len(raw), len(raw)))',
              'np.mean(d[within] >= closest_across) > 0.01',
              'a tolerance alone cannot tell them apart'),
        Claim('w3 = perception.remove_table(perception.crop_box(perception.start(cloud, params.box), params.box),',
              "pieces['Euclidean only'] == pieces['the comparator'] == 8"),
        Claim('w3 = perception.remove_table(perception.crop_box(perception.start(cloud, params.box), params.box),',
              'pieces[\'colour alone (Delta E <= 20)\'] > 8 and pieces["normals\' angle alone (<= 30 deg)"] > 8'),
        Claim('touching, touch_gap = two_boxes("glue", "sticky_notes", 0.001, folder)',
              'leaks.sum() >= 1 and len(without) == 1 and (change[leaks].min() > comparator.colour)'),
        Claim('def my_seams(n_points, i, j, joined, lab, colour, seam_pairs):',
              'np.sum(sealed & contact) == np.sum(package_sealed & contact) == 0'),
        Claim('def my_seams(n_points, i, j, joined, lab, colour, seam_pairs):',
              "sorted((m.object for m in found)) == ['glue', 'sticky_notes'] and min((m.purity for m in found)) > 0.98"),
        Claim('from workbook.learning import chunk_scene',
              'sweep[3][0] < sweep[0][0]',
              'the default cuts contacts that merged'),
        Claim('from workbook.learning import chunk_scene',
              'sweep[3][1] <= sweep[0][1] + 1 and sweep[10][1] > sweep[3][1] + 5',
              'and only a high count shatters objects'),
        Claim('flat = Cloud(raw.points, raw.colors, raw.labels, names=raw.names, viewpoint=raw.viewpoint)   # no pixels: not organised',
              'by_euclid.max() + 1 == 1 and len(big_segments) == 2 and (min(purity) > 0.99)'),
    ],
    "05_features": [
        Claim('n_views = SIZES["views"]',
              "manifest['missed'] == 0 and np.bincount(labels).tolist() == [n_views] * len(names)"),
        Claim('n_lights = SIZES["lights"]',
              'spread([h[:bins] for h in hsv]) < min((spread([h[k * bins:(k + 1) * bins] for h in rgb]) for k in range(3)))'),
        Claim('n_lights = SIZES["lights"]',
              'spread([h[:bins] for h in hsv]) < spread([h[2 * bins:] for h in hsv])',
              'the hue moves less than the value'),
        Claim('cb = 3 * config.colour_bins',
              "closest_by_colour('soap')[0] == 'soap2' and closest_by_colour('biscuits')[0] == 'snacks'"),
        Claim('cb = 3 * config.colour_bins',
              "longest['soap'] > longest['soap2'] and longest['snacks'] > longest['biscuits']"),
        Claim('h = workbook.perception.normal_histogram(soap[0].normals, config.normal_bins).reshape(3, -1)',
              'np.allclose(h.sum(axis=1), 1.0)'),
        Claim('from workbook.perception import estimate_normals',
              'np.median(angle) < 15'),
        Claim('teaching = learning.teaching_set("out/teaching_floating_10", 10, seed=17)',
              "teaching['names'] == names and np.bincount(t_labels).tolist() == [10] * len(names)"),
        Claim('for space in ("hsv", "rgb"):',
              'hsv_gain >= 0.05',
              'colour space: 5 points or more'),
        Claim('for space in ("hsv", "rgb"):',
              "choices['hsv', 32, both] >= choices['hsv', 8, both] + 0.05",
              'bins, with HSV and normals'),
        Claim('for space in ("hsv", "rgb"):',
              "choices['rgb', 8, colour] >= choices['rgb', 32, colour] + 0.05",
              'bins, with RGB: the other way'),
        Claim('for space in ("hsv", "rgb"):',
              "choices['hsv', 8, colour] >= choices['hsv', 8, both] + 0.05",
              'normals, at 8 bins: they cost'),
        Claim('chosen = learning.score(t_clusters, t_labels, FeatureConfig(colour_bins=32, extents=False), use=("colour",))',
              'wrong > 0 and look_alike == wrong',
              'every mistake is within soap/soap2 or biscuits/snacks'),
        Claim('comparisons = {',
              'min(ahead.values()) >= 0.05 - 1e-9',
              'every lesson above holds by 5 points or more on every seed tried (4 views of 80)'),
        Claim('folds = SIZES["folds"]',
              "scores['normals only'] < scores['all three'] - 0.05 and scores['normals only'] == min(scores.values())"),
        Claim('folds = SIZES["folds"]',
              "scores['all three'] >= max(scores.values()) - 0.02",
              '', mode="full"),
        Claim('folds = SIZES["folds"]',
              "min(scores['colour only'], scores['all three']) >= 0.98",
              '', mode="full"),
        Claim('colour_bins = SIZES["colour_bins"]   # try others: [2, 4, 8, 16, 32]',
              'accuracy.min() >= 0.985',
              'every setting does well: none under 0.985', mode="full"),
    ],
    "06_svm": [
        Claim('teaching = learning.teaching_set("out/teaching_floating_10", 10, seed=17)',
              'all(t_grid["sigmoid", C] < t_grid["linear", C] for C in t_Cs if C <= 1) '
              'and all(t_grid["sigmoid", C] <= t_grid["linear", C] + 1 / 80 + 1e-9 for C in t_Cs)',
              'sigmoid is behind the linear kernel up to C = 1, and at most one view of 80 ahead above'),
        Claim('teaching = learning.teaching_set("out/teaching_floating_10", 10, seed=17)',
              "teaching['names'] == names"),
        Claim('teaching = learning.teaching_set("out/teaching_floating_10", 10, seed=17)',
              "t_grid['linear', 1.0] >= t_grid['rbf', 1.0] + 0.05",
              'kernel: 5 points or more'),
        Claim('teaching = learning.teaching_set("out/teaching_floating_10", 10, seed=17)',
              "t_grid['linear', 1.0] >= t_grid['poly', 1.0] + 0.2"),
        Claim('teaching = learning.teaching_set("out/teaching_floating_10", 10, seed=17)',
              "t_grid['poly', 100.0] >= t_grid['poly', 0.01] + 0.2",
              'C, for poly: 20 points or more'),
        Claim('teaching = learning.teaching_set("out/teaching_floating_10", 10, seed=17)',
              "t_grid['rbf', 100.0] >= t_grid['rbf', 0.01] + 0.05",
              'C, for rbf: 5 points or more'),
        Claim('teaching = learning.teaching_set("out/teaching_floating_10", 10, seed=17)',
              'max(linear) - min(linear) <= 0.02',
              'C, for linear: no change'),
        Claim('teaching = learning.teaching_set("out/teaching_floating_10", 10, seed=17)',
              "gain['poly'] > gain['rbf'] > gain['linear']",
              'poly gains most, then rbf'),
        Claim('t_chosen = learning.score(t_clusters, t_labels, kernel="linear", C=1.0)',
              't_wrong > 0 and t_look_alike == t_wrong',
              'every mistake is within soap/soap2 or biscuits/snacks'),
        Claim('comparisons = {',
              'min(poly) >= 0.2',
              'the poly lessons hold by 20 points on every seed'),
        Claim('comparisons = {',
              'min(rbf) >= -0.01 and max(rbf) >= 0.05',
              "rbf's: never clearly the other way, and 5 points or more somewhere"),
        Claim('comparisons = {',
              'min(rbf) < 0.05',
              '... but not on every seed: this lesson is weaker', mode="full"),
        Claim('Cs = SIZES["Cs"]',
              "best['mean'] >= (0.8 if quick() else 0.97) and worst['mean'] < best['mean'] - 0.1"),
        Claim('Cs = SIZES["Cs"]',
              "max(score['rbf', 0.01], score['poly', 0.01]) < score['linear', 0.01]",
              '', mode="full"),
        Claim('Cs = SIZES["Cs"]',
              "min((score[kernel, C] for kernel in ('rbf', 'poly') for C in Cs if C >= 10)) > 0.97",
              '', mode="full"),
        Claim('Cs = SIZES["Cs"]',
              "all((score['linear', C] >= max(score.values()) - 0.005 for C in Cs))",
              'linear within a few views in a thousand of the best at every C', mode="full"),
        Claim('cb = 3 * FeatureConfig().colour_bins',
              "0 < wrong <= 0.02 * len(y) and learning.look_alike_errors(colour_only['raw'], names) == wrong",
              '', mode="full"),
        Claim('full = confusion(make_model(best["kernel"], best["C"]), X, y, names, k=folds)',
              "accuracy >= np.trace(colour_only['raw']) / colour_only['raw'].sum()",
              '', mode="full"),
        Claim('sizes = SIZES["curve"]',
              "curve[0]['mean'] < curve[-1]['mean']"),
        Claim('capture(f"out/capture_06_floating_{n_views}", samples_per_object=n_views, seed=6, progress=False, mode="floating", overwrite=True)',
              "gap['table', per_object[-1]] >= (0.9 if quick() else 0.95)",
              'quick: 8 views, 16 test clusters'),
        Claim('capture(f"out/capture_06_floating_{n_views}", samples_per_object=n_views, seed=6, progress=False, mode="floating", overwrite=True)',
              "ahead['table'] and ahead['floating']",
              'each capture is ahead at one of the scarce counts'),
        Claim('capture(f"out/capture_06_floating_{n_views}", samples_per_object=n_views, seed=6, progress=False, mode="floating", overwrite=True)',
              'cv_error >= 0.05',
              'cross-validation misjudges the scenes by 5 points or more somewhere'),
        Claim('capture(f"out/capture_06_floating_{n_views}", samples_per_object=n_views, seed=6, progress=False, mode="floating", overwrite=True)',
              'all((gap[name, n] >= 0.96 - 1e-9 for name in captures for n in per_object if n >= 20)) '
              'and all((gap[name, per_object[-1]] == 1.0 for name in captures))',
              '', mode="full"),
        Claim('classifier = load_model(DEFAULT_MODEL)',
              "card['cv']['mean'] >= 0.97 and np.all(predicted == y_test)"),
    ],
    "07_recognition": [
        Claim('frames, clouds, recognitions, truths = {}, {}, {}, {}',
              'all(recognitions[w].labels == truths[w] for w in (1, 2, 3))', 'every object of worlds 1-3 labelled right'),
        Claim('whole = np.concatenate([recognitions[w].confidence for w in (1, 2, 3)])',
              'whole.min() >= 0.75 and piece_wrong.sum() >= 10 '
              'and np.median(wrong_margins) <= np.median(piece_margins[~piece_wrong]) - 0.25',
              'whole clusters 0.923 to 1.127; 34 of the 281 labelled pieces wrong, median margin 0.60 (right: 0.94)'),
        Claim('whole = np.concatenate([recognitions[w].confidence for w in (1, 2, 3)])',
              'np.mean(wrong_margins < whole.min()) >= 2 / 3 and wrong_margins.max() >= whole.min()',
              "most wrong pieces below every whole cluster; a few as high as the whole objects"),
        Claim('whole = np.concatenate([recognitions[w].confidence for w in (1, 2, 3)])',
              'piece_wrong[piece_margins < 0.5].mean() >= 0.3 and piece_wrong[piece_margins >= 0.75].mean() <= 0.1 '
              'and piece_wrong[piece_margins < 0.5].mean() >= 4 * piece_wrong[piece_margins >= 0.75].mean()',
              "under 0.5 a label is wrong almost half the time (16 of 36); 0.75 or more: 15 of 214"),
        Claim('strict, worst_error, closest_places = {}, {}, []',
              'set(strict.values()) == {1.0} and max(worst_error.values()) <= 2.0 and min(closest_places) >= 0.0999',
              'strict grading 100%, pick errors within 2 cm, place poses at least 10 cm apart'),
        Claim('records = run_clutter(scenes, seed=0)',
              "rows[-1]['accuracy'] >= 0.95"),
        Claim('n_all, right_all = accuracy_above(0.0)',
              'right_all / n_all < right_half / n_half',
              'the most hidden objects are the hardest'),
        Claim('close_scenes = SIZES["close_scenes"]',
              'gaps.min() >= -0.001 and gaps.max() <= 0.016',
              '0 to 1.5 cm, to the millimetre settling moves them'),
        Claim('from workbook.perception import PerceptionParams, merges_and_fragments, perceive',
              'counts[1, 0] < 0.5 * counts[0, 0]',
              'the comparator undoes most merges (quick 5 to 0, full 16 to 3)'),
        Claim('from workbook.perception import PerceptionParams, merges_and_fragments, perceive',
              'counts[1, 1] > counts[0, 1]',
              'it cuts a few more objects in pieces (quick 1 to 2, full 6 to 8)'),
        Claim('from workbook.perception import PerceptionParams, merges_and_fragments, perceive',
              'counts[2, 1] < 0.5 * counts[1, 1]',
              'recognition joins most of the pieces back (quick 2 to 0, full 8 to 2)'),
        Claim('from workbook.perception import PerceptionParams, merges_and_fragments, perceive',
              'merge_example is not None and fragment_example is not None'),
    ],
    "08_pick_and_place": [
        Claim('worlds = SIZES["worlds"]',
              'all(not r.assist and r.placed_correctly == r.requested == len(load_pick_list(w).items) '
              'and r.knocked_off == () and r.max_penetration_m <= 0.01 for w, r in reports.items())',
              'every world sorted without assist, nothing knocked off, penetration within 1 cm'),
        Claim('camera = Camera.from_scene(scene)',
              'np.allclose(camera.world_from_camera[:3, 3], link_position, atol=1e-06)'),
        Claim('camera = Camera.from_scene(scene)',
              'np.allclose(camera.world_from_camera[:3, 2], looking, atol=1e-06)'),
        Claim('def arm_jacobian(robot, side, q):',
              'len(pos) <= 6 and pos[-1] <= IK_POSITION_TOL and (ang[-1] <= IK_ANGLE_TOL)'),
        Claim('def arm_jacobian(robot, side, q):',
              'q_library is not None and lib_pos <= IK_POSITION_TOL and (lib_ang <= IK_ANGLE_TOL)'),
        Claim('request = next(e for e in entries if e["object_name"] == "soap")',
              "box.extents[1] <= box.extents[0] and candidates[0].kind == 'top' and (candidates[-1].kind == 'side')"),
        Claim('request = next(e for e in entries if e["object_name"] == "soap")',
              'all((abs(g.rotation[:, 1] @ [*box.axes[1], 0]) > 0.999 for g in candidates if g.width == box.extents[1]))'),
        Claim('picker = Picker(scene)          # seed 0, assist off',
              'plan.failure is None'),
        Claim('reachable = [pre_grasp_reachable(g) for g in candidates]',
              'any(reachable)'),
        Claim('voxels = picker.planner.map_voxels',
              'sum((len(c) for c in voxels.values())) > 500'),
        Claim('place_box = next(b for b in scene.world.boxes if b.arm == side)',
              'result.placed and (not result.assisted)'),
        Claim('from workbook.manipulation import clutter_candidates, grasp_clear, FINE_VOXEL, VOXEL',
              "crowded_plan.failure is None and abs(closing[0]) < 0.5 and row.placed and (not row.disturbed)"),
    ],
    "09_challenge": [
        Claim('pose_error = 0.0   # how far each view\'s camera is from the front view\'s turned about z, and from camera_pose',
              'pose_error <= 1e-9', 'every view is the front view turned about z'),
        Claim('looks = SIZES["looks"]', 'all(every_object) and all(all_right)',
              'on every further look each object is found and labelled right'),
        Claim('wrong = [(t, l) for t, l in zip(truth, labels) if l != (UNKNOWN if t in distractors else t)]', 'wrong == []',
              'every catalogue object named, every distractor unknown'),
        Claim('objects = SIZES["objects"]', 'all(d["view"] < 0.5 * d["world"] for d in distances.values())',
              'the view frame halves the distance between the two normal histograms'),
        Claim('front = views[-1].frame.world_from_camera',
              'np.allclose(link_position, front[:3, 3], atol=1e-05)'),
        Claim('points = np.concatenate([v.cloud.points for v in views])',
              'len(voxels) == len(fused) and nearest < 1e-09'),
        Claim('found = perceive_tables(fused, world, views)',
              'all((t is not None for t in truth)) and sorted(truth) == sorted((p.name for p in world.objects))'),
        Claim('is_distractor = np.array([t in distractors for t in truth])',
              'lost_pieces >= 0.1 * piece_right.sum() and len(piece_right) == 20 * (~is_distractor).sum()',
              'a threshold that rejects every distractor also rejects one in ten or more of the right labels of '
              'the hidden pieces (16 of 145)'),
        Claim('wrong = [(t, l) for t, l in zip(truth, labels) if l != (UNKNOWN if t in distractors else t)]',
              'sorted((t for t in truth if t not in distractors)) == sorted(catalogue_objects)'),
        Claim('known = sorted(d for t, d in zip(truth, novelty) if t not in distractors)',
              'mistakes(threshold) == ([], []) and known[-1] < threshold < strangers[0]'),
        Claim('known = sorted(d for t, d in zip(truth, novelty) if t not in distractors)',
              'mistakes(known[-1] - 0.01)[0] and mistakes(strangers[0])[1]',
              "below: one object lost; at the brick's: it passes"),
        Claim('image = snapshot(job)',
              "not report.assist and report.looked_around"),
        Claim('image = snapshot(job)',
              "report.requested == len(catalogue_objects)"),
        Claim('image = snapshot(job)',
              "report.placed_correctly == report.requested == 8"),
        Claim('image = snapshot(job)',
              "report.distractors_labelled == ()"),
        Claim('image = snapshot(job)',
              "list(report.recognised) == sorted(catalogue_objects)"),
        Claim('image = snapshot(job)',
              "report.knocked_off == ()"),
        Claim('image = snapshot(job)',
              "report.max_penetration_m <= 0.01"),
    ],
    "10_your_own_objects": [
        Claim('result = import_models([MODEL], WORK / "tin.yaml")',
              "report['collision'] == 'box from the SDF' and report['texture'] == [128, 128] and (report['mass'] == 0.25)"),
        Claim('entry = yaml.safe_load((WORK / "tin.yaml").read_text())["objects"]["tea_tin"]',
              "80 < tilts['hull'] < 100 and tilts['box'] < 0.01"),
        Claim('check_stands(versions["hull"])',
              "'tea_tin does not stand' in message and 'collision: {box: {size: [' in message"),
        Claim('catalogue_file = WORK / "catalogue.yaml"',
              "'tea_tin' in card['classes'] and card['cv']['mean'] >= 0.9"),
        Claim('world.objects = [Placement("tea_tin", (0.55, 0.05, 0.61, 0.6, 0.0, 0.0)),',
              'len(truth) == 3 and all((label == match.object for label, match in zip(found.labels, truth)))'),
    ],
    "12_gazebo_files": [
        Claim('result = import_models(sorted(p for p in REAL.iterdir() if p.is_dir()), WORK / "database" / "catalogue.yaml")',
              "len(result['objects']) == 8 and all(r['stability']['tilt_degrees'] < 1.0 for r in result['objects'])",
              "the eight database objects stand"),
        Claim('scene_world = load_world(WORK / "world" / "world.yaml")',
              "report.placed_correctly == report.requested == 3", "3 of 3 placed in the right box"),
    ],
}


def is_grader(source: str) -> bool:
    """An exercise's grader cell: it calls one of workbook.exercises' grade_ functions."""
    return re.search(r"\bgrade_\w+\(", source) is not None


def code_cell(source: str):
    import nbformat
    cell = nbformat.v4.new_code_cell(INSERTED + "\n" + source)
    return cell


def claim_code(index: int, claim: Claim) -> str:
    check = claim.check.replace("quick()", '__import__("workbook").quick()')
    return (f"try:\n    __wb_claims__.append(({index}, bool({check}), ''))\n"
            f"except Exception as e:\n    __wb_claims__.append(({index}, False, f'{{type(e).__name__}}: {{e}}'))")


def experiment_code(index: int, experiment: Experiment, source: str) -> str:
    assert source.count(experiment.old) == 1, f"the cell does not hold {experiment.old!r} once"
    changed = source.replace(experiment.old, experiment.new)
    return (f"import contextlib as __wb_c, io as __wb_io\n__wb_out = __wb_io.StringIO()\ntry:\n"
            f"    with __wb_c.redirect_stdout(__wb_out):\n        exec({changed!r}, dict(globals()))\n"
            f"    __wb_claims__.append(({index}, {experiment.shows!r} in __wb_out.getvalue(), __wb_out.getvalue()[-300:]))\n"
            f"except Exception as e:\n    __wb_claims__.append(({index}, False, f'{{type(e).__name__}}: {{e}}'))")


def instrument(nb, stem: str, quick: bool):
    """Inserts, in memory, the cells that record the claims of `stem` that
    hold in this mode, run its experiments and drive the sliders; returns
    those claims and experiments."""
    claims = [c for c in CLAIMS.get(stem, []) + EXPERIMENTS.get(stem, [])
              if c.mode in ("both", "quick" if quick else "full")]
    checks = {}
    for index, claim in enumerate(claims):
        where = [i for i, c in enumerate(nb.cells) if c.cell_type == "code"
                 and claim.after in [line.strip() for line in c.source.splitlines()]]
        assert len(where) == 1, f"{stem}: {len(where)} code cells hold the line {claim.after!r}"
        code = (experiment_code(index, claim, nb.cells[where[0]].source) if isinstance(claim, Experiment)
                else claim_code(index, claim))
        checks.setdefault(where[0], []).append(code)
    for i in sorted(checks, reverse=True):
        nb.cells.insert(i + 1, code_cell("\n".join(checks[i])))
    nb.cells.insert(0, code_cell("__wb_claims__ = []\n" + RECORD))
    nb.cells.append(code_cell(DRIVE + f"\nimport json\nprint({REPORT!r} + json.dumps("
                                      "{'claims': __wb_claims__, 'sliders': __wb_drive_sliders()}))"))
    return claims


def collect(nb, claims, stem: str):
    """Takes the inserted cells out again and checks what they reported."""
    last = nb.cells[-1]
    text = "".join(o.get("text", "") for o in last.outputs if o.output_type == "stream")
    nb.cells[:] = [c for c in nb.cells if not c.source.startswith(INSERTED)]
    assert REPORT in text, f"{stem}: the notebook did not report its claims: {last.outputs}"
    report = json.loads(text.split(REPORT, 1)[1])
    failed = [f"{claims[i].check}  ({claims[i].says or 'after ' + claims[i].after})"
              + (f": {error}" if error else "") for i, held, error in report["claims"] if not held]
    assert not failed, f"{stem}: claims that do not hold:\n" + "\n".join(failed)
    assert sorted(i for i, _, _ in report["claims"]) == list(range(len(claims))), f"{stem}: a claim was not checked"
    if any("live(" in c.source for c in nb.cells if c.cell_type == "code"):
        assert report["sliders"]["calls"], f"{stem}: it shows sliders, but none was driven"
    check_sliders(report["sliders"], stem)
    check_graders(nb, stem)
    return report


def check_graders(nb, stem: str):
    """An exercise's grader cell, run on the committed stub, fails (so that
    nbgrader counts it) with one line saying "not done yet": not the
    grader's traceback, and nothing else."""
    for cell in nb.cells:
        if cell.cell_type == "code" and is_grader(cell.source):
            shown = [(o.output_type, o.get("traceback", [])) for o in cell.outputs]
            assert len(shown) == 1 and shown[0][0] == "error" and len(shown[0][1]) == 1 \
                and "not done yet" in shown[0][1][0], f"{stem}: the grader of the stub showed {shown}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_no_code_cell_but_an_exercise_grader_asserts(path):
    nb = json.loads(path.read_text())
    for i, cell in enumerate(nb["cells"]):
        source = "".join(cell["source"])
        if cell["cell_type"] == "code" and not is_grader(source):
            assert not re.search(r"^\s*assert\b", source, flags=re.M), f"{path.name} cell {i} asserts"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_quick_mode_chooses_sizes_in_the_setup_cell_only(path):
    code = [("".join(c["source"])) for c in json.loads(path.read_text())["cells"] if c["cell_type"] == "code"]
    later = [i for i, source in enumerate(code) if "quick()" in source and i > 0]
    assert not later, f"{path.name}: code cells {later} (counting code cells only) call quick()"


def test_every_claim_and_experiment_names_a_notebook():
    assert set(CLAIMS) | set(EXPERIMENTS) <= {p.stem for p in NOTEBOOKS}


def test_no_claim_is_checked_in_quick_mode_only():
    """CI checks the claims in full mode only (make test-full), so a claim
    that holds in quick mode alone would never be checked there."""
    quick_only = [(stem, c.check) for table in (CLAIMS, EXPERIMENTS) for stem, claims in table.items()
                  for c in claims if c.mode not in ("both", "full")]
    assert not quick_only, quick_only


import test_notebook_11  # noqa: E402  (notebook 11's claims are in that file, which adds them to CLAIMS)
CLAIMS_FROM = (test_notebook_11,)
