# Pick list of test world 1, in the order the robot should pick.
# `group` names the drop box: red (left arm) or green (right arm).
test_scene_num: 1
object_list:
  - {name: biscuits, group: green}
  - {name: soap, group: green}
  - {name: soap2, group: red}
