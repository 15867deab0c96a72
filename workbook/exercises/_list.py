"""The exercises of the notebooks, one entry each: notebook, function, grader, nbgrader id and points."""
from __future__ import annotations

import importlib
from dataclasses import dataclass


@dataclass(frozen=True)
class Exercise:
    """One graded exercise: the learner writes `function` in the notebook
    `notebook` (file stem); `grader` (a name in this module) grades it.
    nbgrader ids: `grade_id` is the solution cell's, `grade_id + "_grade"`
    the grader cell's, worth `points`."""

    notebook: str
    function: str
    grader: str
    grade_id: str
    points: int
    title: str

    @property
    def grader_id(self) -> str:
        return self.grade_id + "_grade"

    def grade(self, fn) -> bool:
        return getattr(importlib.import_module("workbook.exercises"), self.grader)(fn)


EXERCISES = (
    Exercise("01_scene_and_camera", "my_depth_to_points", "grade_depth_to_points", "ex01_depth_to_points", 2,
             "back-projection"),
    Exercise("02_filtering", "my_radius_outlier", "grade_radius_outlier", "ex02_radius_outlier", 2,
             "radius outlier filter"),
    Exercise("03_ransac", "my_fit_plane", "grade_plane_fit", "ex03_fit_plane", 3, "RANSAC plane"),
    Exercise("04_clustering", "my_cluster_labels", "grade_cluster_labels", "ex04_cluster_labels", 2,
             "clusters from neighbour pairs"),
    Exercise("05_features", "my_normal_histogram", "grade_normal_histogram", "ex05_normal_histogram", 2,
             "normal histogram"),
    Exercise("06_svm", "my_confusion_matrix", "grade_confusion_matrix", "ex06_confusion_matrix", 2,
             "confusion matrix"),
    Exercise("07_recognition", "my_pick_request", "grade_pick_request", "ex07_pick_request", 2, "pick request"),
    Exercise("08_pick_and_place", "my_grasp_width_yaw", "grade_grasp_width_yaw", "ex08_grasp_width_yaw", 2,
             "grasp width and yaw"),
    Exercise("09_challenge", "my_novelty_threshold", "grade_novelty_threshold", "ex09_novelty_threshold", 2,
             "unknown-object threshold"),
    Exercise("10_your_own_objects", "my_tilt_degrees", "grade_tilt_degrees", "ex10_tilt_degrees", 2,
             "tilt from upright"),
    Exercise("11_learned_features", "my_colour_grid", "grade_colour_grid", "ex11_colour_grid", 2,
             "the mean colour of each grid cell"),
    Exercise("12_gazebo_files", "my_sdf_pose", "grade_sdf_pose", "ex12_sdf_pose", 2, "an SDF pose as a transform"),
)
