# Test world 2: five objects on the main table.
name: world2
test_scene_num: 2
objects:
  - {name: biscuits, pose: [0.57, -0.246, 0.61, -0.82]}
  - {name: book, pose: [0.59, 0.28, 0.61, 0.00]}
  - {name: glue, pose: [0.634, 0.132, 0.6095, 0.00]}
  - {name: soap, pose: [0.56, 0.00, 0.61, 0.00]}
  - {name: soap2, pose: [0.46, 0.225, 0.6125, 0.00]}
