# The four objects of database_objects.yaml that fit the PR2's open gripper, and the beer, which does not
# (11 cm across, the gripper opens 9.5 cm): its request is reported as too wide to grasp.
test_scene_num: 5
object_list:
  - {name: coke_can, group: green}
  - {name: cricket_ball, group: green}
  - {name: wood_cube_5cm, group: red}
  - {name: plastic_cup, group: red}
  - {name: beer, group: green}
