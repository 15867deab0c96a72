# Test world 1: three objects on the main table. Poses are x, y, z (m) and
# yaw (rad) of each object's origin, as in the original exercise.
name: world1
test_scene_num: 1
objects:
  - {name: biscuits, pose: [0.54, -0.24, 0.61, -0.80]}
  - {name: soap, pose: [0.56, 0.00, 0.61, -1.35]}
  - {name: soap2, pose: [0.46, 0.22, 0.6125, 0.00]}
