"""The classifier and its data: training-set capture, the SVM, its model card, the studies of notebooks 05 and 06, and notebook 11's learned features.

The public names are imported from the private modules below on first use.
"""
from .._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    '_capture': ['CAPTURE_MARGIN', 'CAPTURE_ORDER', 'CAPTURE_PARAMS', 'CAPTURE_VERSION', 'CaptureConfig', 'FLOATING_MARGIN', 'above_table', 'capture', 'capture_chunk', 'capture_scene', 'capture_settings', 'capture_view', 'chunk_arrays', 'chunk_scene', 'random_pose'],
    '_capture_files': ['CHUNK_ARRAYS', 'MAX_CHUNK_BYTES', 'MAX_CHUNK_UNPACKED', 'MAX_MANIFEST_BYTES', 'chunk_files', 'load_capture', 'read_chunk', 'read_manifest'],
    '_card': ['CARD_SUFFIX', 'MAX_CARD_BYTES', 'MAX_CLASSES', 'MAX_MODEL_BYTES', 'MAX_MODEL_UNPACKED', 'MAX_NOVELTY_BYTES', 'MAX_SCHEMA_BYTES', 'MODEL_NODES', 'TRUSTED_TYPES', 'card_path', 'model_binding', 'normalised_zip', 'novelty_path', 'read_card', 'read_model_files', 'write_model_files', 'write_npz'],
    '_classifier': ['C_VALUES', 'Classifier', 'DEFAULT_C', 'DEFAULT_KERNEL', 'KERNELS', 'NOVELTY_QUANTILE', 'NOVELTY_REFERENCE', 'NoveltyTest', 'PARTIAL_FRACTION', 'UNKNOWN', 'colour_part', 'cross_validate', 'fit_novelty', 'folds', 'load_model', 'make_model', 'nearest_reference', 'save_model', 'svm_margins'],
    '_learned': ['ALPHA', 'GRID_CELLS', 'HIDDEN', 'MAX_ITER', 'grid_cells', 'grid_features', 'held_out_growth', 'make_learner', 'occupancy_colour_grid'],
    '_teach': ['LOOK_ALIKES', 'TEACHING_CONFIG', 'columns', 'compare', 'confused_pairs', 'difference', 'features', 'look_alike_errors', 'off_diagonal', 'parts', 'save_training_report', 'score', 'teaching_set'],
    '_training': ['confusion', 'data_hash', 'dataset_features', 'learning_curve', 'library_versions', 'normalised_confusion', 'partial_features', 'partial_views', 'study', 'subset_per_class', 'train'],
    '_versions': ['KNOWN_COMPATIBLE', 'RUNNING', 'check_versions'],
})
