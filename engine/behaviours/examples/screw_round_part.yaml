# Screw three sides of a round part by turning the rotary table (thesis Fig. 2.6b): the robot
# turns the passive table itself (latch onto the handle, retract the plungers, turn, engage),
# so its tool changer must be free for each turn: screwdriver back in the rack between sides.
# The table ends at the middle index, next to both ends, so every turn is to a neighbour.
behaviour: screw_round_part
description: Fasten one screw on each of three sides of a round part on the rotary table.
outcomes: [finished, failed]
states:
  home:
    type: move_joint_pose
    args: {skill: home}
    transitions: {done: side_1, failed: failed}
  side_1:
    type: behaviour
    behaviour: screw_side
    args: {index: 0}
    transitions: {finished: side_2, failed: failed}
  side_2:
    type: behaviour
    behaviour: screw_side
    args: {index: 1}
    transitions: {finished: side_3, failed: failed}
  side_3:
    type: behaviour
    behaviour: screw_side
    args: {index: 2}
    transitions: {finished: ready, failed: failed}
  ready:
    type: move_joint_pose
    args: {skill: home}
    transitions: {done: middle, failed: failed}
  middle:
    type: turn_table
    args: {index: 1}
    transitions: {done: park, failed: failed}
  park:
    type: move_joint_pose
    args: {skill: home}
    transitions: {done: finished, failed: failed}
