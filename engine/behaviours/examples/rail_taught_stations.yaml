# Reposition the robot with rail programs taught by guidance (thesis 3.2). Each program is a
# named entry of the skill store (kind reconfiguration), taught on the console's Teach screen
# in program mode: latch onto the rail anchor, record, release the brakes, guide the robot
# along the rail, engage, record. To move station B, teach rail_to_station_b again: this
# behaviour does not change.
behaviour: rail_taught_stations
description: Go to station B and back with the taught rail programs.
parameters:
  dwell: {type: number, default: 1.0, min: 0.0, max: 60.0, doc: "time at station B [s]"}
outcomes: [finished, failed]
states:
  home:
    type: move_joint_pose
    args: {skill: home}
    transitions: {done: to_station_b, failed: failed}
  to_station_b:
    type: taught_program
    args: {program: rail_to_station_b}
    autonomy: {done: low}
    transitions: {done: station_pose, failed: failed}
  station_pose:
    type: move_joint_pose
    args: {skill: home}
    transitions: {done: dwell, failed: failed}
  dwell:
    type: wait
    args: {seconds: $param.dwell}
    transitions: {done: to_station_a, failed: failed}
  to_station_a:
    type: taught_program
    args: {program: rail_to_station_a}
    transitions: {done: park, failed: failed}
  park:
    type: move_joint_pose
    args: {skill: home}
    transitions: {done: finished, failed: failed}
