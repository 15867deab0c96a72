"""The simulated tabletop in PyBullet: the scene, the RGB-D camera, the PR2, collision shapes and the stability check.

The public names are imported from the private modules below on first use.
"""
from .._lazy import attach

__getattr__, __dir__, __all__ = attach(__name__, {
    '_camera': ['Camera', 'Frame', 'Intrinsics', 'Lighting', 'NO_NOISE', 'NoiseModel', 'RENDER_NEAR', 'add_noise', 'camera_pose', 'depth_to_points', 'frame_to_cloud', 'look_at'],
    '_collision': ['fitted_box', 'mesh_collision', 'shape_vertices'],
    '_robot': ['CONTINUOUS_RANGE', 'FINGER_FRICTION', 'HOME', 'IK_ANGLE_TOL', 'IK_DAMPING', 'IK_ITERATIONS', 'IK_MAX_STEP', 'IK_POSITION_TOL', 'IK_SEEDS', 'PenetrationMonitor', 'Robot', 'SPEED_FRACTION', 'quat_angle'],
    '_rotations': ['rotation_error'],
    '_scene': ['FLOOR_COLOUR', 'LEG_SIZE', 'SETTLE_SECONDS', 'STILL_SPEED', 'STILL_SPIN', 'STILL_STEPS', 'Scene', 'TABLE_COLOUR', 'TABLE_TOP_THICKNESS', 'TIME_STEP', 'aabb_corners', 'build_scene', 'close_spare_client', 'drop_box_body', 'drop_box_panels', 'object_body', 'object_shapes', 'spare_client', 'table_body'],
    '_stability': ['DROP', 'MAX_TILT_DEGREES', 'SETTLE_STEPS', 'SPOT', 'Settled', 'box_fix', 'check_stands', 'settle_alone', 'settle_catalogue', 'tilt_degrees'],
})
