# The original exercise's format: each drop box's name (the arm), group and the centre of its opening.
dropbox:
  - name: left
    group: red
    position: [0, 0.71, 0.605]
  - name: right
    group: green
    position: [0, -0.71, 0.605]
