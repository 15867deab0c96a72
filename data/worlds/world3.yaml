# Test world 3: all eight objects; the glue stands partly hidden behind the book.
# A pose may give roll and pitch too: [x, y, z, yaw, roll, pitch].
name: world3
test_scene_num: 3
objects:
  - {name: biscuits, pose: [0.59, -0.23, 0.61, 0.00]}
  - {name: book, pose: [0.50, 0.08, 0.61, -1.76]}
  - {name: eraser, pose: [0.60, 0.2655, 0.615, 0.00]}
  - {name: glue, pose: [0.62, 0.13, 0.6095, 0.00]}
  - {name: snacks, pose: [0.4176, -0.3612, 0.61, 0.00, 0.016, -0.028]}
  - {name: soap, pose: [0.68, 0.00, 0.61, 0.10]}
  - {name: soap2, pose: [0.46, -0.05, 0.6125, -1.57]}
  - {name: sticky_notes, pose: [0.45, 0.22, 0.61, 0.00]}
