"""The arm's motions around a grasp, planned before anything moves: straight
tool lines found by IK (each pose seeded by the one before) and checked
against the planner's collision map, the pick's descent, approach, lift and
rise, and the carry into a drop box.

    motions = ArmMotions(planner, rng, params)        # params: picker.PickParams
    plan, why = motions.plan_grasp("left", grasp, transit)   # a GraspMotions, or None and the reason

Every search stops on counts (IK starts, RRT-Connect samples), never on the clock.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._grasps import Grasp, ObjectBox
from ..geometry import rpy_matrix


@dataclass(frozen=True)
class GraspMotions:
    """The arm configurations (each (7,)) of one pick, in the order they run:
    `above` the object at the transit height, `descend` from there to the
    pre-grasp, `approach` to the grasp, `lift` straight up, and `rise` back
    to the transit height (empty when the lift already reaches it)."""

    above: np.ndarray
    descend: list
    approach: list
    lift: list
    rise: list


class ArmMotions:
    """Motion planning for `Picker` with `planner` (a planning.Planner, its
    robot copy set like the simulated one), drawing random IK starts from
    `rng` (a numpy Generator, shared with the picker) and the lengths and
    counts of `params` (a picker.PickParams)."""

    def __init__(self, planner, rng, params):
        self.planner, self.rng, self.params = planner, rng, params

    def line(self, side, grasp_from: Grasp, grasp_to: Grasp, seed, steps: int = 4):
        """IK solutions along the straight tool path between two poses (each
        seeded by the previous), or None if a point cannot be reached."""
        qs, q = [], seed
        for s in np.linspace(0, 1, steps + 1)[1:]:
            pose = grasp_from.moved(s * (grasp_to.position - grasp_from.position))
            q = self.planner.robot.ik(side, pose.position, grasp_to.quaternion, seed=q, rng=self.rng)
            if q is None:
                return None
            qs.append(q)
        return qs

    def checked_line(self, side, start: Grasp, end: Grasp, seed, ignore=(), steps: int = 4, margin=None):
        """`line`, and every segment of it collision-free: (configurations, None) or (None, reason)."""
        qs = self.line(side, start, end, seed, steps)
        if qs is None:
            return None, "unreachable"
        path = [seed] + qs
        if not all(self.planner.segment_free(side, a, b, ignore, margin) for a, b in zip(path[:-1], path[1:])):
            return None, "in collision"
        return qs, None

    def plan_grasp(self, side, grasp: Grasp, transit: float, ignore=()):
        """Every configuration of a pick, or (None, reason): `descend` from the
        `transit` height (m) down to the pre-grasp, `approach` to the grasp,
        `lift`, and `rise` back to the transit height. All collision-free;
        `ignore` (the target's own voxels) is left out of the map from the
        pre-grasp on. An arm reaches a pose in many ways: up to
        `params.ik_tries` IK solutions for the pre-grasp are tried (the later
        ones from random starts)."""
        reason = "unreachable"
        for k in range(self.params.ik_tries):
            seed = None if k == 0 else self.rng.uniform(self.planner.robot.lower[side], self.planner.robot.upper[side])
            plan, reason = self._plan_grasp_from(side, grasp, transit, ignore, seed)
            if plan is not None:
                return plan, None
        return None, reason

    def _plan_grasp_from(self, side, grasp: Grasp, transit: float, ignore, seed):
        pl, margin = self.planner, self.params.close_margin
        pre = grasp.moved(-self.params.pre_grasp * grasp.approach)
        q_pre = pl.robot.ik(side, pre.position, pre.quaternion, seed=seed, rng=self.rng)
        if q_pre is None:
            return None, "unreachable"
        if not pl.free(side, q_pre):
            return None, "pre-grasp in collision"
        above = Grasp(grasp.kind, np.array([*pre.position[:2], max(transit, pre.position[2])]), grasp.rotation,
                      grasp.width)
        up, why = self.checked_line(side, pre, above, q_pre)
        if up is None:
            return None, f"descent {why}"
        approach, why = self.checked_line(side, pre, grasp, q_pre, ignore, margin=margin)
        if approach is None:
            return None, f"approach {why}"
        lifted = grasp.moved([0, 0, self.params.lift])
        lift, why = self.checked_line(side, grasp, lifted, approach[-1], ignore, steps=3, margin=margin)
        if lift is None:
            return None, f"lift {why}"
        top = lifted.moved([0, 0, max(0.0, transit - lifted.position[2])])
        rise = self.line(side, lifted, top, lift[-1], steps=2) if top.position[2] > lifted.position[2] + 1e-3 else []
        if rise is None:
            return None, "rise unreachable"
        return GraspMotions(above=up[-1], descend=up[::-1][1:] + [q_pre], approach=approach, lift=lift,
                            rise=rise), None

    def plan_release(self, side, grasp: Grasp, box_obj: ObjectBox, place, start, transit: float, ignore=(),
                      max_searches: int | None = None):
        """From `start` (7,) at the `transit` height (m) with the object in
        hand: a path to above `place` (3,) (the box's opening), and the line
        down to where the object's bottom is `params.place_clearance` above
        the rim, the tool turned about z in a few ways. `ignore`: the voxels
        the object itself left behind on the table. At most `max_searches`
        (default `params.release_searches`) carry paths are planned. Returns
        (carry path, lower line, paths planned), the first two None if none
        was found."""
        max_searches = self.params.release_searches if max_searches is None else max_searches
        hang = grasp.position[2] - box_obj.bottom
        release = np.array([place[0], place[1], place[2] + self.params.place_clearance + hang])
        above = release.copy()
        above[2] = max(transit, release[2])
        searches = 0
        for yaw in (0.0, np.pi / 2, -np.pi / 2, np.pi):
            if searches >= max_searches:
                break
            g_above = Grasp(grasp.kind, above, rpy_matrix(0.0, 0.0, yaw) @ grasp.rotation, grasp.width)
            q_above = self.planner.robot.ik(side, g_above.position, g_above.quaternion, rng=self.rng)
            if q_above is None:
                continue
            lower, _ = self.checked_line(side, g_above, Grasp(grasp.kind, release, g_above.rotation, grasp.width),
                                          q_above, ignore, steps=3)
            if lower is None:
                continue
            carry = self.planner.plan(side, start, q_above, ignore=ignore, max_iterations=self.params.plan_iterations)
            searches += 1
            if carry is not None:
                return carry, lower, searches
        return None, None, searches
