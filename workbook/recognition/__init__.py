"""Recognition: labels for the clusters, fragments joined or dropped, pick requests, and the look around for the challenge.

The public names are imported from the private modules below on first use.
"""
from .._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    '_fragments': ['DROPPED', 'FragmentRule', 'JOINED', 'find_fragments', 'join_clouds'],
    '_recognise': ['IDENTITY', 'MAX_POSITION', 'MAX_REQUESTS', 'ORIGINAL_PASS', 'ORIGINAL_TOLERANCE', 'REQUEST_KEYS', 'Recognition', 'SLOT_MARGIN', 'STRICT_TOLERANCE', 'card_matches_catalogue', 'default_classifier', 'grade', 'load_requests', 'place_slot', 'plan_requests', 'recognize', 'write_requests'],
    '_survey': ['ABOVE_TABLE', 'LOOK_YAWS', 'View', 'best_view', 'fuse', 'look_around', 'object_tables', 'perceive_tables', 'table_params', 'turn_base'],
})
