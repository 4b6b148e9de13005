# Headlight X07 (thesis 4.1.3, Fig. 4.2b): insert the LWR drive, the heat shield and the bulb
# holder, then fasten the screw. Switching from X82 needs only the hexapod reconfiguration in
# the first state (the cell plans the
# path from wherever the top plates are, 3.23). KPIs as in Table 4.3:
# heat-shield height and screw height [mm] against LSL/USL (Table 4.4), LWR drive and bulb
# holder OK/NOK. `cell run headlight_x07 --autonomy full`; `cell kpi report` after repeats.
# The OK/NOK parts are judged by a person in the thesis (visual inspection); here the cell's
# measuring station judges them (`source: station_seated`): NOK when the part missed its seat,
# stands short of it or was pressed into it (the run then ends failed). Heights are measured by
# the station on the assembly as it came out (`source: station_height`), above the taught
# housing datum: the run's tolerances (cell.yaml `variation:`) move them. On a cell without a
# station (the fake cell) the station is ideal: the flange height above the datum.
behaviour: headlight_x07
description: Assemble headlight housing X07 (LWR drive, heat shield, bulb holder, screw).
outcomes: [finished, failed]
states:
  fixture:
    type: reconfigure_hexapods
    args: {to: X07}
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
    args: {skill: x07_lwr_drive_pick, offset: [0.0, 0.0, 0.08], speed: 0.1}
    transitions: {done: lwr_drive_open, failed: failed}
  lwr_drive_open:
    type: gripper_open
    transitions: {done: lwr_drive_descend, failed: failed}
  lwr_drive_descend:
    type: move_cartesian_pose
    args: {skill: x07_lwr_drive_pick, speed: 0.05}
    transitions: {done: lwr_drive_grasp, failed: failed}
  lwr_drive_grasp:
    type: gripper_close
    args: {force: 20.0}
    transitions: {done: lwr_drive_lift, empty: failed, failed: failed}
  lwr_drive_lift:
    type: move_cartesian_pose
    args: {skill: x07_lwr_drive_pick, offset: [0.0, 0.0, 0.08], speed: 0.05}
    transitions: {done: lwr_drive_transfer, failed: failed}
  lwr_drive_transfer:
    type: play_skill
    args: {skill: x07_lwr_drive_transfer}
    transitions: {done: lwr_drive_insert, failed: failed}
  lwr_drive_insert:
    type: move_cartesian_pose
    args: {skill: x07_lwr_drive_seat, speed: 0.03}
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
    args: {skill: x07_lwr_drive_seat, offset: [0.0, 0.0, 0.08], speed: 0.05}
    transitions: {done: lwr_drive_home, failed: failed}
  lwr_drive_home:
    type: move_joint_pose
    args: {skill: home}
    transitions: {done: heat_shield_above, failed: failed}
  lwr_drive_nok:
    type: gripper_open
    doc: the LWR drive was damaged (NOK); release and end the run
    transitions: {done: failed, failed: failed}
  heat_shield_above:
    type: move_cartesian_pose
    args: {skill: x07_heat_shield_pick, offset: [0.0, 0.0, 0.08], speed: 0.1}
    transitions: {done: heat_shield_open, failed: failed}
  heat_shield_open:
    type: gripper_open
    transitions: {done: heat_shield_descend, failed: failed}
  heat_shield_descend:
    type: move_cartesian_pose
    args: {skill: x07_heat_shield_pick, speed: 0.05}
    transitions: {done: heat_shield_grasp, failed: failed}
  heat_shield_grasp:
    type: gripper_close
    args: {force: 20.0}
    transitions: {done: heat_shield_lift, empty: failed, failed: failed}
  heat_shield_lift:
    type: move_cartesian_pose
    args: {skill: x07_heat_shield_pick, offset: [0.0, 0.0, 0.08], speed: 0.05}
    transitions: {done: heat_shield_transfer, failed: failed}
  heat_shield_transfer:
    type: play_skill
    args: {skill: x07_heat_shield_transfer}
    transitions: {done: heat_shield_insert, failed: failed}
  heat_shield_insert:
    type: move_cartesian_pose
    args: {skill: x07_heat_shield_seat, speed: 0.03}
    transitions: {done: heat_shield_release, failed: failed}
  heat_shield_release:
    type: gripper_open
    transitions: {done: heat_shield_check, failed: failed}
  heat_shield_check:
    type: measure
    args: {kpi: heat_shield_height, source: station_height, feature: heat_shield,
           datum: x07_housing_datum, scale: 1000.0,
           lsl: 10.5, usl: 11.5, target: 11.0, unit: mm}
    transitions: {ok: heat_shield_retreat, nok: heat_shield_nok, failed: failed}
  heat_shield_retreat:
    type: move_cartesian_pose
    args: {skill: x07_heat_shield_seat, offset: [0.0, 0.0, 0.08], speed: 0.05}
    transitions: {done: heat_shield_home, failed: failed}
  heat_shield_home:
    type: move_joint_pose
    args: {skill: home}
    transitions: {done: bulb_holder_above, failed: failed}
  heat_shield_nok:
    type: move_cartesian_pose
    doc: out of specification; recorded for Run@Rate, the assembly goes on
    args: {skill: x07_heat_shield_seat, offset: [0.0, 0.0, 0.08], speed: 0.05}
    transitions: {done: heat_shield_home, failed: failed}
  bulb_holder_above:
    type: move_cartesian_pose
    args: {skill: x07_bulb_holder_pick, offset: [0.0, 0.0, 0.08], speed: 0.1}
    transitions: {done: bulb_holder_open, failed: failed}
  bulb_holder_open:
    type: gripper_open
    transitions: {done: bulb_holder_descend, failed: failed}
  bulb_holder_descend:
    type: move_cartesian_pose
    args: {skill: x07_bulb_holder_pick, speed: 0.05}
    transitions: {done: bulb_holder_grasp, failed: failed}
  bulb_holder_grasp:
    type: gripper_close
    args: {force: 20.0}
    transitions: {done: bulb_holder_lift, empty: failed, failed: failed}
  bulb_holder_lift:
    type: move_cartesian_pose
    args: {skill: x07_bulb_holder_pick, offset: [0.0, 0.0, 0.08], speed: 0.05}
    transitions: {done: bulb_holder_transfer, failed: failed}
  bulb_holder_transfer:
    type: play_skill
    args: {skill: x07_bulb_holder_transfer}
    transitions: {done: bulb_holder_insert, failed: failed}
  bulb_holder_insert:
    type: move_cartesian_pose
    args: {skill: x07_bulb_holder_seat, speed: 0.03}
    transitions: {done: bulb_holder_release, failed: failed}
  bulb_holder_release:
    type: gripper_open
    transitions: {done: bulb_holder_check, failed: failed}
  bulb_holder_check:
    type: measure
    args: {kpi: bulb_holder_ok, source: station_seated, feature: bulb_holder}
    transitions: {ok: bulb_holder_retreat, nok: bulb_holder_nok, failed: failed}
  bulb_holder_retreat:
    type: move_cartesian_pose
    args: {skill: x07_bulb_holder_seat, offset: [0.0, 0.0, 0.08], speed: 0.05}
    transitions: {done: bulb_holder_home, failed: failed}
  bulb_holder_home:
    type: move_joint_pose
    args: {skill: home}
    transitions: {done: place_gripper, failed: failed}
  bulb_holder_nok:
    type: gripper_open
    doc: the bulb holder was damaged (NOK); release and end the run
    transitions: {done: failed, failed: failed}
  place_gripper:
    type: place_tool
    args: {tool: gripper}
    transitions: {done: pick_screwdriver, failed: failed}
  pick_screwdriver:
    type: pick_tool
    args: {tool: screwdriver}
    transitions: {done: screwdriver_ready, failed: failed}
  screwdriver_ready:
    type: move_joint_pose
    args: {skill: home}
    transitions: {done: screw_above, failed: failed}
  screw_above:
    type: move_cartesian_pose
    args: {skill: x07_screw_seat, offset: [0.0, 0.0, 0.08], speed: 0.1}
    transitions: {done: screw_descend, failed: failed}
  screw_descend:
    type: move_cartesian_pose
    args: {skill: x07_screw_seat, speed: 0.03}
    transitions: {done: fasten, failed: failed}
  fasten:
    type: screw
    args: {mode: torque, target: 2.0, limit: 20.0, speed: 20.0}
    transitions: {done: screw_check, failed: failed}
  screw_check:
    type: measure
    args: {kpi: screw_height, source: station_height, feature: screw, datum: x07_screw_datum,
           scale: 1000.0,
           lsl: 21.8, usl: 22.8, target: 22.3, unit: mm}
    transitions: {ok: screw_retreat, nok: screw_retreat, failed: failed}
  screw_retreat:
    type: move_cartesian_pose
    args: {skill: x07_screw_seat, offset: [0.0, 0.0, 0.08], speed: 0.05}
    transitions: {done: screw_home, failed: failed}
  screw_home:
    type: move_joint_pose
    args: {skill: home}
    transitions: {done: place_screwdriver, failed: failed}
  place_screwdriver:
    type: place_tool
    args: {tool: screwdriver}
    transitions: {done: park, failed: failed}
  park:
    type: move_joint_pose
    args: {skill: home}
    transitions: {done: finished, failed: failed}
