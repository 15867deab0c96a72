"""What every layer shares: the one error type, the workbook's own files, checked reading of untrusted files, and where tasks run.

The public names are imported from the private modules below on first use.
"""
from .._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    '_code_digest': ['PACKAGE', 'code_digest', 'code_digest_now', 'files_changed', 'package_files'],
    '_errors': ['EXCERPT', 'MESSAGE_LIMIT', 'WorkbookError', 'WorkbookWarning', 'excerpt', 'one_line', 'quiet_import'],
    '_fields': ['FileContext', 'HEX_COLOUR', 'INSTANCE', 'INSTANCE_RULE', 'NAME', 'NAME_RULE', 'instance_name', 'instance_names', 'is_number', 'object_of', 'parse_colour', 'parse_mapping', 'parse_number', 'parse_section', 'parse_vector', 'parse_whole', 'valid_name'],
    '_files': ['LineDict', 'MAX_DEPTH', 'MAX_NAME', 'MAX_NODES', 'MAX_NUMBER_DIGITS', 'MAX_YAML_BYTES', 'atomic_write', 'atomic_write_text', 'check_out_dir', 'check_out_file', 'checked_path', 'load_yaml', 'parse_yaml', 'read_bytes', 'read_json', 'read_text', 'regular_file'],
    '_resources': ['DEFAULT_CATALOGUE', 'DEFAULT_MODEL', 'KINDS', 'resource_dir'],
    '_scaleout': ['Backend', 'CHECK_PAUSE', 'CONNECT_TIMEOUT', 'MadeBy', 'SCHEDULER_ENV', 'WORKER_CHECKS', 'exit_with_parent', 'has_a_worker', 'worker_path'],
})
