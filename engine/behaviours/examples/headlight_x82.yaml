# Headlight X82 (thesis 4.1.3, Fig. 4.2a): insert the LWR drive only. Switching from X07 needs
# only the hexapod reconfiguration in the first state. KPI: LWR drive OK/NOK (Table 4.3).
# The OK/NOK parts are judged by a person in the thesis (visual inspection); here the cell's
# measuring station judges them (`source: station_seated`; ideal on the fake cell).
behaviour: headlight_x82
description: Assemble headlight housing X82 (LWR drive).
outcomes: [finished, failed]
states:
  fixture:
    type: reconfigure_hexapods
    args: {to: X82}
    autonomy: {done: high}
    transitions: {done: home, failed: failed}
  home:
    type: move_joint_pose
    args: {skill: home}
    transitions: {done: pick_gripper, failed: failed}
  pick_gripper:
    type: pick_tool
    args: {tool: gripper}
    transitions: {done: gripper_ready, failed: failed}
  gripper_ready:
    type: move_joint_pose
    args: {skill: home}
    transitions: {done: lwr_drive_above, failed: failed}
  lwr_drive_above:
    type: move_cartesian_pose
    args: {skill: x82_lwr_drive_pick, offset: [0.0, 0.0, 0.08], speed: 0.1}
    transitions: {done: lwr_drive_open, failed: failed}
  lwr_drive_open:
    type: gripper_open
    transitions: {done: lwr_drive_descend, failed: failed}
  lwr_drive_descend:
    type: move_cartesian_pose
    args: {skill: x82_lwr_drive_pick, speed: 0.05}
    transitions: {done: lwr_drive_grasp, failed: failed}
  lwr_drive_grasp:
    type: gripper_close
    args: {force: 20.0}
    transitions: {done: lwr_drive_lift, empty: failed, failed: failed}
  lwr_drive_lift:
    type: move_cartesian_pose
    args: {skill: x82_lwr_drive_pick, offset: [0.0, 0.0, 0.08], speed: 0.05}
    transitions: {done: lwr_drive_transfer, failed: failed}
  lwr_drive_transfer:
    type: play_skill
    args: {skill: x82_lwr_drive_transfer}
    transitions: {done: lwr_drive_insert, failed: failed}
  lwr_drive_insert:
    type: move_cartesian_pose
    args: {skill: x82_lwr_drive_seat, speed: 0.03}
    transitions: {done: lwr_drive_release, failed: failed}
  lwr_drive_release:
    type: gripper_open
    transitions: {done: lwr_drive_check, failed: failed}
  lwr_drive_check:
    type: measure
    args: {kpi: lwr_drive_ok, source: station_seated, feature: lwr_drive}
    transitions: {ok: lwr_drive_retreat, nok: lwr_drive_nok, failed: failed}
  lwr_drive_retreat:
    type: move_cartesian_pose
    args: {skill: x82_lwr_drive_seat, offset: [0.0, 0.0, 0.08], speed: 0.05}
    transitions: {done: lwr_drive_home, failed: failed}
  lwr_drive_home:
    type: move_joint_pose
    args: {skill: home}
    transitions: {done: place_gripper, failed: failed}
  lwr_drive_nok:
    type: gripper_open
    doc: the LWR drive was damaged (NOK); release and end the run
    transitions: {done: failed, failed: failed}
  place_gripper:
    type: place_tool
    args: {tool: gripper}
    transitions: {done: park, failed: failed}
  park:
    type: move_joint_pose
    args: {skill: home}
    transitions: {done: finished, failed: failed}
