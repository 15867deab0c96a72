"""The PR2's picks: grasps from a cluster, motion planning, the arm's motions, the picker and why a pick failed.

The public names are imported from the private modules below on first use.
"""
from .._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    '_collision_map': ['FINE_VOXEL', 'NEAR_TARGET', 'VOXEL', 'perception_map', 'target_pieces', 'unique_cells', 'voxel_runs', 'voxelize'],
    '_failures': ['Failure', 'FailureKind'],
    '_grasps': ['Grasp', 'GraspParams', 'ObjectBox', 'check_at_least', 'clutter_candidates', 'grasp_candidates', 'grasp_clear', 'object_box', 'side_grasp', 'tool_frame'],
    '_motions': ['ArmMotions', 'GraspMotions'],
    '_picker': ['NEIGHBOUR_REACH', 'PickParams', 'PickPlan', 'PickResult', 'Picker', 'RISE_JUMP', 'inside_box'],
    '_planning': ['CHECK_STEP', 'COMPOUND_LIMIT', 'Held', 'MARGIN', 'Planner', 'RRT_ITERATIONS', 'SHORTCUT_TRIES', 'SLOW_SEARCH'],
})
