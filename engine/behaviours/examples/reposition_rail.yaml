# Reposition the robot on its passive rail (thesis 2.1.4.1, 3.2): the robot latches onto the
# fixed anchor, releases the carriage brakes and pushes its own base, engages the brakes and
# unlatches; at the new station it moves to its taught start pose; then it comes back.
behaviour: reposition_rail
description: Push the robot along the rail to another station and back.
parameters:
  distance: {type: number, default: 0.1, min: -0.1, max: 0.1,
             doc: "how far to move along the rail [m]"}
  back: {type: number, default: -0.1, min: -0.1, max: 0.1,
         doc: "displacement of the return move [m] (minus distance to come back)"}
  dwell: {type: number, default: 1.0, min: 0.0, max: 60.0, doc: "time at the station [s]"}
outcomes: [finished, failed]
states:
  home:
    type: move_joint_pose
    args: {skill: home}
    transitions: {done: move_out, failed: failed}
  move_out:
    type: move_rail
    args: {position: $param.distance, relative: true}
    autonomy: {done: low}
    transitions: {done: station_pose, failed: failed}
  station_pose:
    type: move_joint_pose
    args: {skill: home}
    transitions: {done: dwell, failed: failed}
  dwell:
    type: wait
    args: {seconds: $param.dwell}
    transitions: {done: move_back, failed: failed}
  move_back:
    type: move_rail
    args: {position: $param.back, relative: true}
    transitions: {done: park, failed: failed}
  park:
    type: move_joint_pose
    args: {skill: home}
    transitions: {done: finished, failed: failed}
