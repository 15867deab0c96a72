test_scene_num: 7
object_list:
  - {name: coke_can, group: green}
  - {name: wood_cube_5cm, group: red}
  - {name: plastic_cup, group: red}
