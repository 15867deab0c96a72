"""The workbook's long jobs: the main sorting job, clutter series and importing Gazebo model folders.

The public names are imported from the private modules below on first use.
"""
from .._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    '_clutter': ['CLEARANCE', 'CLOSE_GAPS', 'FAMILIES', 'VISIBILITY_BINS', 'accuracy_by_visibility', 'check_family', 'clutter_pick_scene', 'clutter_scene', 'fill_clutter', 'nearest_gaps', 'pick_pose_accuracy', 'pickable_objects', 'run_clutter', 'run_clutter_picks', 'true_grasp_axes'],
    '_importer': ['DEFAULT_MASS', 'HULL_TILT_DEGREES', 'IMAGE_SUFFIXES', 'Imported', 'MAX_FACES', 'MAX_MTL_BYTES', 'MESH_SUFFIXES', 'cmd_import_models', 'import_models', 'read_gazebo_folder', 'read_plain_mesh'],
    '_sorting': ['TOPPLE_ANGLE', 'disturbed', 'judge_run', 'knocked_off', 'on_tables', 'recognise_tables', 'recognise_view', 'run_scene', 'run_world', 'settle', 'snapshot'],
})
