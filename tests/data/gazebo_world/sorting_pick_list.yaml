# The pick list of sorting.world, in the original exercise's pick_list_N.yaml format.
test_scene_num: 4
object_list:
  - {name: coke_can, group: green}
  - {name: cricket_ball, group: green}
  - {name: plastic_cup, group: red}
  - {name: wood_cube_5cm, group: red}
