# The challenge world: the catalogue objects stand on tables to the robot's
# left and right, at two heights, among distractors that are not in the
# catalogue. The robot has to turn on its base to see them. The drop boxes
# stand in front, on a low table, where both arms reach them.
# This world replaces the default tables and boxes with its own.
name: challenge
test_scene_num: 4
distractors: ../distractors.yaml
tables:
  front: {centre: [0.65, 0.0], size: [0.5, 1.0], height: 0.45, yaw: 0.0}
  left: {centre: [0.1, 0.78], size: [0.8, 0.36], height: 0.61, yaw: 0.0}
  right: {centre: [0.1, -0.78], size: [0.8, 0.36], height: 0.76, yaw: 0.0}
boxes:
  - {name: left, arm: left, group: red, colour: "#c0392b", position: [0.62, 0.25, 0.655], size: [0.35, 0.3, 0.205], wall: 0.01}
  - {name: right, arm: right, group: green, colour: "#27ae60", position: [0.62, -0.25, 0.655], size: [0.35, 0.3, 0.205], wall: 0.01}
objects:
  # left table, top at z = 0.61
  - {name: biscuits, pose: [-0.15, 0.75, 0.61, 0.3]}
  - {name: soap, pose: [0.05, 0.70, 0.61, 1.2]}
  - {name: book, pose: [0.22, 0.80, 0.61, 0.0]}
  - {name: glue, pose: [0.38, 0.70, 0.61, 0.0]}
  - {name: duck, pose: [0.12, 0.86, 0.61, 2.0], distractor: true}
  # right table, top at z = 0.76
  - {name: snacks, pose: [-0.15, -0.78, 0.76, -0.2]}
  - {name: soap2, pose: [0.05, -0.70, 0.76, 0.5]}
  - {name: sticky_notes, pose: [0.22, -0.75, 0.76, 0.0]}
  - {name: eraser, pose: [0.38, -0.70, 0.76, 1.0]}
  - {name: mug, pose: [0.15, -0.87, 0.76, 0.0], distractor: true}
  - {name: brick, pose: [-0.02, -0.87, 0.76, 0.4], distractor: true}
