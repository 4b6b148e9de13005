# One side of the round part (thesis Fig. 2.6b): turn the passive rotary table to the side's
# index through its handle, take the screwdriver, fasten one screw from above, record the final
# torque, put the screwdriver back. Included three times by screw_round_part.
behaviour: screw_side
description: Turn the table to one side of the round part and fasten its screw.
parameters:
  index: {type: number, default: 0, min: 0, max: 2, doc: "table index of the side"}
outcomes: [finished, failed]
states:
  start:
    type: move_joint_pose
    args: {skill: home}
    transitions: {done: turn, failed: failed}
  turn:
    type: turn_table
    args: {index: $param.index}
    transitions: {done: unwind, failed: failed}
  unwind:
    # Back to the home configuration in joint space: a long turn leaves the wrist wound up,
    # and the straight approach to the tool rack would leave the arm's reach from there.
    type: move_joint_pose
    args: {skill: home}
    transitions: {done: pick_screwdriver, failed: failed}
  pick_screwdriver:
    type: pick_tool
    args: {tool: screwdriver}
    transitions: {done: ready, failed: failed}
  ready:
    type: move_joint_pose
    args: {skill: home}
    transitions: {done: above, failed: failed}
  above:
    type: move_cartesian_pose
    args: {skill: round_part_screw, offset: [0.0, 0.0, 0.08], speed: 0.1}
    transitions: {done: descend, failed: failed}
  descend:
    type: move_cartesian_pose
    args: {skill: round_part_screw, speed: 0.03}
    transitions: {done: fasten, failed: failed}
  fasten:
    type: screw
    args: {mode: torque, target: 1.5, limit: 20.0, speed: 20.0}
    transitions: {done: check, failed: failed}
  check:
    type: measure
    args: {kpi: round_part_torque, source: userdata, key: screw_result.torque,
           lsl: 1.4, usl: 1.6, target: 1.5, unit: N m}
    transitions: {ok: retreat, nok: retreat, failed: failed}
  retreat:
    type: move_cartesian_pose
    args: {skill: round_part_screw, offset: [0.0, 0.0, 0.08], speed: 0.05}
    transitions: {done: place_screwdriver, failed: failed}
  place_screwdriver:
    type: place_tool
    args: {tool: screwdriver}
    transitions: {done: finished, failed: failed}
