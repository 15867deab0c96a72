"""The workbook's long jobs: the main sorting job, clutter series and importing Gazebo model folders.

The public names are imported from the private modules below on first use.
"""
from .._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    '_clutter': ['CLEARANCE', 'CLOSE_GAPS', 'FAMILIES', 'VISIBILITY_BINS', 'accuracy_by_visibility', 'check_family', 'clutter_pick_scene', 'clutter_scene', 'failures_by_kind', 'fill_clutter', 'nearest_gaps', 'pick_figures', 'pick_pose_accuracy', 'pickable_objects', 'picks_disturbing', 'run_clutter', 'run_clutter_picks', 'true_grasp_axes'],
    '_gazebo_folder': ['COM_EDGE', 'MAX_OBJECT_EXTENT', 'read_gazebo_folder', 'read_model', 'table_top'],
    '_import_grip': ['GripperFit', 'gripper_fit', 'narrowest_width'],
    '_import_world': ['BOX_SIZE', 'TABLE_HEIGHTS', 'import_world', 'read_dropbox'],
    '_import_physics': ['STAND_DEGREES', 'settle_imported'],
    '_imported': ['DEFAULT_MASS', 'Furniture', 'Imported', 'read_plain_mesh'],
    '_importer': ['import_models', 'write_imported'],
    '_mesh_files': ['IMAGE_SUFFIXES', 'MAX_FACES', 'MAX_MTL_BYTES', 'MESH_SUFFIXES', 'read_mesh'],
    '_judge': ['TOPPLE_ANGLE', 'disturbed', 'judge_run', 'knocked_off', 'on_tables', 'settle', 'up_axes'],
    '_report': ['PickRecord', 'RunReport', 'RunTotals', 'SeenCluster', 'failure_from_text'],
    '_sorting': ['recognise_tables', 'recognise_view', 'run_scene', 'run_world'],
})
