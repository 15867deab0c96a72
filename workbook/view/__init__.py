"""Pictures: matplotlib figures for the notebooks and meshcat viewers of clouds, clusters and the robot.

The public names are imported from the private modules below on first use.
"""
from .._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    '_palette': ['CLUSTER_COLOURS', 'cluster_colour'],
    '_plots': ['TABLE_BOX', 'figure_png', 'live', 'plot_cloud', 'plot_clusters', 'plot_frame', 'plot_frame_and_cloud', 'plot_ik_errors', 'plot_images', 'plot_noise_model', 'plot_ransac_iterations', 'plot_scores', 'plot_stages', 'plot_sweep', 'save_figure'],
    '_plots_recognition': ['plot_confusion', 'plot_failure', 'plot_grid', 'plot_histograms', 'plot_normal_histograms', 'plot_novelty', 'plot_visibility'],
    '_snapshot': ['snapshot'],
    '_viewer': ['BACKGROUND', 'CAMERA_FOV_DEG', 'PlaneGeometry', 'camera_frustum', 'clear', 'draw_box', 'frame_view', 'framing', 'hex_colour', 'object_centre', 'object_node_rotation', 'object_node_transform', 'scene_paths', 'set_view', 'show_camera', 'show_cloud', 'show_clusters', 'show_label', 'show_labels', 'show_pass_through', 'show_points', 'show_scene', 'start_viewer'],
    '_viewer_robot': ['Recorder', 'robot_link_transforms', 'robot_visuals', 'show_grasp', 'show_object_box', 'show_robot', 'show_voxels', 'update_robot', 'voxel_mesh'],
})
