# The two open drop boxes. `position` is the place reference of the original
# exercise (x, y, z in metres): the centre of the box's opening.
boxes:
  - name: left
    arm: left
    group: red
    colour: "#c0392b"
    position: [0.0, 0.71, 0.605]
    size: [0.4, 0.3, 0.3]     # outer x, y, z; the box stands on its side table
    wall: 0.01
  - name: right
    arm: right
    group: green
    colour: "#27ae60"
    position: [0.0, -0.71, 0.605]
    size: [0.4, 0.3, 0.3]
    wall: 0.01
