# Objects that are NOT in the catalogue, for the challenge world: the
# recognition has to say "unknown" to them. Same format as catalogue.yaml.
palettes:
  toy: ["#f2c230", "#d94f2b", "#3a6fd8"]
objects:
  duck:
    shape: mesh
    mesh: pybullet_data/duck.obj
    texture_image: pybullet_data/duckCM.png
    scale: 0.05
    rpy: [1.5708, 0.0, 0.0]
    mass: 0.1
  mug:
    shape: cylinder
    size: [0.08, 0.08, 0.1]
    mass: 0.2
    texture: {palette: toy, pattern: dots, seed: 21}
  brick:
    shape: box
    size: [0.1, 0.05, 0.06]
    mass: 0.2
    texture: {palette: toy, pattern: checks, seed: 22}
