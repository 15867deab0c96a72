"""Graders for the notebooks' exercises, one or more per notebook.

Each grader calls the learner's function on test inputs, compares it with the
package's own (tested) computation, and on a mismatch raises `ExerciseFailed`
with one sentence naming the mistake (its `mistake` attribute names it for
tests and class grading). A grader that passes prints what it checked and
returns True. The graders refuse the package's own function (and the
reference solution) passed as the answer.

`EXERCISES` lists every exercise: its notebook, the function the learner
writes, its grader, and its nbgrader grade_id and points. In a notebook the
graders use fixed, visible test inputs; under `drawn_from(secret)` they draw
them from a secret seed instead (`case_seed`), which is how `grade-notebooks`
judges a class outside the learners' kernels (`workbook.grading`), against
the package's own answers (`REFERENCES`). The reference solutions are in
`workbook.exercises.solutions`, which a hand-out copy leaves out.
"""
from .._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    '_camera': ['grade_depth_to_points'],
    '_clustering': ['grade_cluster_labels'],
    '_colour_grid': ['grade_colour_grid'],
    '_confusion': ['grade_confusion_matrix'],
    '_core': ['ExerciseFailed', 'case_seed', 'drawn_from', 'refuse_reference', 'solution_source'],
    '_filtering': ['grade_radius_outlier'],
    '_grasp': ['grade_grasp_width_yaw'],
    '_histogram': ['grade_normal_histogram'],
    '_list': ['EXERCISES', 'Exercise'],
    '_novelty': ['grade_novelty_threshold'],
    '_plane': ['grade_plane_fit'],
    '_pose': ['grade_sdf_pose'],
    '_references': ['FORBIDDEN', 'REFERENCES'],
    '_requests': ['grade_pick_request'],
    '_tilt': ['grade_tilt_degrees'],
})
