"""The perception pipeline: filters, the table plane, clustering and the edge-aware comparator, and each cluster's features.

The public names are imported from the private modules below on first use.
"""
from .._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    '_clustering': ['centroids', 'dbscan_clusters', 'euclidean_clusters', 'filter_sizes', 'grid_clusters'],
    '_comparator': ['Comparator', 'GROW_ROUNDS', 'KDTREE_NEIGHBOURS', 'KDTREE_NORMAL_NEIGHBOURS', 'NORMAL_STEP', 'SEAM_PIECE', 'SEAM_ROUNDS', 'SPACING_RATIO', 'kdtree_normals', 'kdtree_segments', 'lab_colours', 'line_spacing', 'organised_segments'],
    '_features': ['FEATURES_VERSION', 'FeatureConfig', 'GridNormals', 'box_extents', 'channel_histograms', 'cluster_features', 'cluster_normals', 'colour_histogram', 'estimate_normals', 'extents', 'features_of', 'normal_histogram', 'rgb_to_hsv', 'view_frame_normals'],
    '_filters': ['AXES', 'check_cloud', 'column_bounds', 'crop', 'crop_index', 'pass_through', 'statistical_outlier', 'voxel_grid'],
    '_neighbourhood': ['GRID_PAD', 'Neighbourhood', 'NormalsStage'],
    '_organised': ['ImageNeighbours', 'RING', 'grid_normals', 'grid_outlier', 'is_organised', 'outlier_mask'],
    '_pipeline': ['CLUSTER_METHODS', 'PerceptionParams', 'PerceptionResult', 'SEGMENT_FIELDS', 'STAGES', 'Stage', 'StageLog', 'check_order', 'cloud_labels', 'cluster_labels', 'clusters_of', 'perceive', 'split_clusters'],
    '_plane': ['PlaneResult', 'fit_plane_ransac', 'open3d_plane', 'orient_up', 'plane_from_points', 'point_plane_distance', 'ransac_plane'],
    '_stages': ['OUTLIER_METHODS', 'crop_box', 'downsample', 'drop_outliers', 'join_neighbours', 'outlier_method_name', 'remove_table', 'start'],
    '_truth': ['ClusterMatch', 'majority_label', 'match_clusters', 'merges_and_fragments'],
    '_writeup_order': ['WRITEUP_ORDER', 'perceive_writeup', 'writeup_params'],
})
