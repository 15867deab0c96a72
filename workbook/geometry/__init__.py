"""Geometry without a simulator: the coloured point cloud, rigid transforms and an object's footprint.

The public names are imported from the private modules below on first use.
"""
from .._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    '_cloud': ['BACKGROUND', 'CLOUD_FORMATS', 'Cloud', 'MAX_CLOUD_BYTES', 'MAX_CLOUD_POINTS', 'NOISE', 'all_finite', 'load_cloud'],
    '_footprint': ['Footprint', 'footprint'],
    '_transforms': ['apply', 'make_transform', 'rpy_matrix'],
})
