# The eight Gazebo database objects that are not furniture (tests/data/real_models, imported as they are) on
# the workbook's table, with its two drop boxes: the four that fit the PR2's open gripper in front, the four
# too wide for it (beer, bowl, drill, hammer) behind them.
name: database_objects
test_scene_num: 5
objects:
  - {name: coke_can, pose: [0.52, -0.3, 0.61, 0.0]}
  - {name: cricket_ball, pose: [0.52, -0.1, 0.61, 0.0]}
  - {name: wood_cube_5cm, pose: [0.54, 0.08, 0.61, 0.5]}
  - {name: plastic_cup, pose: [0.55, 0.242, 0.61, 0.0]}
  - {name: beer, pose: [0.7, -0.18, 0.61, 0.0]}
  - {name: drill, pose: [0.76, -0.36, 0.61, 0.0]}
  - {name: bowl, pose: [0.75, 0.04, 0.61, 0.0]}
  - {name: hammer, pose: [0.74, 0.3, 0.61, 0.0]}
