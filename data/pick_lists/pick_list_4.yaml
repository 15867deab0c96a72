# Pick list of the challenge world: what stands to the left goes into the
# red box, what stands to the right into the green one.
test_scene_num: 4
object_list:
  - {name: biscuits, group: red}
  - {name: soap, group: red}
  - {name: book, group: red}
  - {name: glue, group: red}
  - {name: snacks, group: green}
  - {name: soap2, group: green}
  - {name: sticky_notes, group: green}
  - {name: eraser, group: green}
