"""What the table holds, as data: the object catalogue, worlds and pick lists, textures, the PR2's model and Gazebo SDF files.

The public names are imported from the private modules below on first use.
"""
from .._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    '_catalogue': ['COLLISIONS', 'COM_MARGIN', 'Catalogue', 'CollisionSpec', 'DATA_DIR', 'IMAGE_SUFFIXES', 'MAX_ANGLE', 'MAX_COLOURS', 'MAX_EXTENT', 'MAX_FRICTION', 'MAX_IMAGE_BYTES', 'MAX_IMAGE_SIDE', 'MAX_MASS', 'MAX_MESH_BYTES', 'MAX_OBJECTS', 'MAX_SCALE', 'MAX_SEED', 'MESH_SUFFIXES', 'ObjectSpec', 'PATTERNS', 'PRIMITIVES', 'SHAPES', 'TextureSpec', 'check_image', 'load_catalogue'],
    '_fingerprint': ['catalogue_hash'],
    '_robot_model': ['ARMS', 'ARM_JOINTS', 'ArmJoint', 'BASE_JOINT', 'CAMERA_MOUNT', 'CAMERA_PITCH', 'DARK', 'FINGER_OFFSET', 'FINGER_PAD', 'FINGER_TRAVEL', 'GREY', 'LIGHT', 'PALM_BOX', 'TOOL_OFFSET', 'TORSO_JOINT', 'TORSO_LIMITS', 'URDF_PATH', 'arm_joints', 'make_urdf', 'write_urdf'],
    '_sdf': ['GAZEBO_COLOURS', 'GEOMETRIES', 'Geometry', 'MAX_XML_BYTES', 'centre_of_mass', 'element_pose', 'floats', 'geometry_of', 'ignored', 'inside', 'is_static', 'line_of', 'link_collision', 'link_visuals', 'newest_sdf', 'pose_matrix', 'read_xml', 'resolve_uri', 'sdf_link', 'visual_colour'],
    '_textures': ['MAX_TEXTURE_SIDE', 'TEXTURE_SIZE', 'WRAP_FRACTION', 'cache_dir', 'camera_texture', 'obj_text', 'primitive_assets', 'texture_image'],
    '_worlds': ['BOXES_FILE', 'CameraSpec', 'DropBox', 'LAYOUT_FILE', 'MAX_BOXES', 'MAX_FURNITURE', 'MAX_HEIGHT', 'MAX_PLACED', 'MAX_REACH', 'MAX_SCENE_NUM', 'MAX_TABLES', 'PICK_LISTS', 'PickItem', 'PickList', 'Placement', 'RobotMount', 'Table', 'WORLD_NAME', 'WORLD_NAMES', 'World', 'load_boxes', 'load_layout', 'load_pick_list', 'load_world', 'pick_list_path', 'world_path', 'world_pick_list'],
})
