# The workbook's object catalogue: the eight objects of the original exercise.
#
# Sizes are the collision-box extents of the reference figures (x, y, z in
# metres) and `yaw` is the turn of that box inside the object's frame (rad).
# Each object's origin is the centre of its footprint, on the table top.
# The glue is modelled as a stick (a cylinder of 0.032 m diameter: the
# reference box's 0.054 m width includes the scanned mesh's clip).
#
# Two pairs share a palette on purpose, so that colour alone confuses them
# and shape has to help: soap / soap2 and biscuits / snacks.
# Bring your own objects with `--catalogue FILE` (same format; a `shape: mesh`
# entry takes `mesh`, `texture_image`, `scale`, `rpy` and `mass`).

palettes:
  bakery: ["#c8742c", "#8a2f1c", "#f3d36b", "#3b1d0e"]   # biscuits, snacks
  fresh: ["#e6edf5", "#2f6fb5", "#7fc3e8", "#1b2a4a"]    # soap, soap2
  library: ["#1f5e3a", "#e8e2c8", "#b8872f", "#10241a"]  # book
  craft: ["#6d3fa0", "#f4f4f4", "#e0c341", "#2b1740"]    # glue
  office: ["#f5e33b", "#f29bc1", "#57c7e3", "#333333"]   # sticky_notes
  school: ["#f08aa0", "#ffffff", "#4a4a4a"]              # eraser

objects:
  biscuits:
    shape: box
    size: [0.19, 0.06, 0.15]
    yaw: 2.2
    mass: 0.1
    friction: 0.8
    texture: {palette: bakery, pattern: stripes, seed: 1}
  soap:
    shape: box
    size: [0.14, 0.065, 0.1]
    yaw: -1.05
    mass: 0.1
    friction: 0.8
    texture: {palette: fresh, pattern: waves, seed: 2}
  soap2:
    shape: box
    size: [0.065, 0.04, 0.105]
    yaw: -1.0
    mass: 0.1
    friction: 0.8
    texture: {palette: fresh, pattern: label, seed: 3}
  book:
    shape: box
    size: [0.13, 0.02, 0.206]
    yaw: 2.3
    mass: 0.1
    friction: 0.8
    texture: {palette: library, pattern: label, seed: 4}
  glue:
    shape: cylinder
    size: [0.032, 0.032, 0.133]
    yaw: -0.95
    mass: 0.1
    friction: 0.8
    texture: {palette: craft, pattern: bands, seed: 5}
  sticky_notes:
    shape: box
    size: [0.043, 0.055, 0.12]
    yaw: 0.68
    mass: 0.1
    friction: 0.8
    texture: {palette: office, pattern: checks, seed: 6}
  snacks:
    shape: box
    size: [0.165, 0.06, 0.235]
    yaw: 2.1
    mass: 0.1
    friction: 0.8
    texture: {palette: bakery, pattern: dots, seed: 7}
  eraser:
    shape: box
    size: [0.135, 0.06, 0.05]
    yaw: -0.95
    mass: 0.1
    friction: 0.8
    texture: {palette: school, pattern: bands, seed: 8}
