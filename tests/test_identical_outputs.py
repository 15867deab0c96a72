"""The fast paths give the plain ways' answers: what the speed work may not change.

Each test runs a shortcut of the pipeline or the planner against the plain
computation it replaced (bench/identical.py checks the whole pipeline on
203 recorded frames; these check the pieces, each on cases made to hit its
edges).
"""
from __future__ import annotations

import numpy as np
import pybullet as pb
import pytest

from workbook.geometry import Cloud
from workbook.manipulation import Planner
from workbook.perception import Comparator, ImageNeighbours, PerceptionParams, lab_colours
from workbook.world import load_world


def organised(rng, shape=(24, 32), missing=0.2) -> Cloud:
    """A noisy organised cloud of a tilted plane with `missing` of its pixels gone."""
    rows, cols = np.mgrid[:shape[0], :shape[1]]
    kept = np.flatnonzero(rng.random(rows.size) >= missing)
    points = np.stack([cols.ravel() * 0.003, rows.ravel() * 0.003, 1.0 + rows.ravel() * 0.001], axis=1)[kept]
    points += rng.normal(0.0, 0.001, points.shape)
    return Cloud(points, rng.random((len(kept), 3)), pixels=kept, image_shape=shape,
                 viewpoint=np.array([0.05, 0.03, 0.0]))


@pytest.mark.parametrize("seed", range(4))
def test_the_grid_outlier_filters_nearest_neighbour_is_the_plain_minimum(seed):
    rng = np.random.default_rng(seed)
    neighbours = ImageNeighbours(organised(rng))
    neighbours.drop(rng.random(len(neighbours)) > 0.1)      # rejects: nobody's neighbour afterwards
    i, j, d = neighbours.pairs
    plain = np.full(len(neighbours), np.inf)
    np.fmin.at(plain, i, d)
    np.fmin.at(plain, j, d)
    got = neighbours.nearest()
    assert np.isinf(got).any() and np.isfinite(got).any()   # lonely points and neighbours both
    np.testing.assert_array_equal(got, plain)


def test_lab_colours_are_the_matrix_products_to_a_rounding():
    codes = np.random.default_rng(0).integers(0, 256, (5000, 3))
    rgb = np.vstack([codes / 255.0, [[0, 0, 0], [1, 1, 1], [0.01, 0.0, 0.02]]])   # black and near black too
    srgb_to_xyz = np.array([[0.4124564, 0.3575761, 0.1804375], [0.2126729, 0.7151522, 0.0721750],
                            [0.0193339, 0.1191920, 0.9503041]])
    c = np.rint(rgb * 255) / 255
    linear = np.where(c > 0.04045, ((c + 0.055) / 1.055) ** 2.4, c / 12.92)
    xyz = linear @ srgb_to_xyz.T / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > 216 / 24389, np.cbrt(xyz), (24389 / 27 * xyz + 16) / 116)
    plain = np.stack([116 * f[:, 1] - 16, 500 * (f[:, 0] - f[:, 1]), 200 * (f[:, 1] - f[:, 2])], axis=1)
    np.testing.assert_allclose(lab_colours(rgb), plain, rtol=0, atol=1e-10)


def test_the_segment_thresholds_live_in_one_comparator():
    params = PerceptionParams().with_(segment_seam_pairs=0, segment_gap=0.004, cluster_tolerance=0.02)
    assert params.comparator == Comparator(tolerance=0.02, gap=0.004, seam_pairs=0)
    assert params.with_(cluster_tolerance=0.01).comparator.tolerance == 0.01   # the tolerance follows the pipeline's
    assert PerceptionParams().comparator == Comparator()


def plain_collisions(planner, side, q, margin) -> list:
    """The check without broad phases: every obstacle and every self-collision pair asked of PyBullet."""
    r, client = planner.robot, planner.client
    r.set_arm(side, q)
    arm, pairs = planner.arm_pairs[side]
    obstacles = list(planner.furniture.items()) + [(n, b) for n, bodies in planner.map_bodies.items() for b in bodies]
    hits = []
    for name, body in obstacles:
        if name not in hits and any(c[3] in arm for c in pb.getClosestPoints(r.body, body, margin,
                                                                               physicsClientId=client)):
            hits.append(name)
    if any(pb.getClosestPoints(r.body, r.body, 0.0, linkIndexA=a, linkIndexB=b, physicsClientId=client)
           for a, b in pairs):
        hits.append("self")
    return hits


def test_the_planners_broad_phases_change_no_answer():
    rng = np.random.default_rng(3)
    with Planner(load_world(3)) as planner:
        top = load_world(3).tables["main"]
        cloud = np.column_stack([rng.uniform(0.45, 0.9, 4000), rng.uniform(-0.4, 0.4, 4000),
                                 rng.uniform(top.height, top.height + 0.15, 4000)])
        planner.set_map({"objects": cloud})
        answers = []
        for side in ("left", "right"):
            for _ in range(60):
                q = rng.uniform(planner.robot.lower[side], planner.robot.upper[side])
                got = planner.collisions(side, q)
                assert got == plain_collisions(planner, side, q, planner.margin)
                answers.append(bool(got))
        assert 0 < sum(answers) < len(answers)      # both free and colliding configurations were asked
