# The fixed furniture of the tabletop, in the world frame (metres, radians;
# z up, x forward from the robot, y to its left). The robot's base stands at
# the origin facing +x.

tables:
  main:
    centre: [0.6, 0.0]      # x, y of the table's centre
    size: [0.55, 1.0]       # footprint along the table's own x and y
    height: 0.61            # z of the top surface: objects rest at z = 0.61
    yaw: 0.0
  side_left:
    centre: [0.0, 0.7]
    size: [0.36, 0.7]
    height: 0.40
    yaw: 1.5708             # turned 90 degrees
  side_right:
    centre: [0.0, -0.7]
    size: [0.36, 0.7]
    height: 0.40
    yaw: 1.5708

# Until the PR2 lands, a placeholder stands where the robot will: a base box
# and a mast carrying the camera at the PR2's torso height.
robot:
  base_size: [0.65, 0.65, 0.29]
  base_link_z: 0.051        # base_footprint -> base_link
  torso_origin: [-0.05, 0.0, 0.939]   # torso_lift_link from base_link
  torso_lift: 0.0           # torso joint position, metres

camera:
  mount: [0.065, 0.0, 0.4]  # from torso_lift_link
  pitch: 0.75               # pitched down, rad
  width: 640
  height: 480
  hfov: 1.5                 # horizontal field of view, rad
  near: 0.5                 # depth kept from here ...
  far: 4.5                  # ... to here, metres
