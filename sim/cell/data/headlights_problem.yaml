name: headlights
description: Two automotive headlight housings (X07, X82; approximate convex-piece meshes) on three passive
  hexapods, thesis 4.2.3
hexapods:
- name: H1
  base_bounds:
    x: &id001 [-0.4, 0.4]
    y: &id002 [-0.4, 0.4]
    z: &id003 [0.0, 0.0]
    a: &id004 [0.0, 0.0]
    b: &id005 [0.0, 0.0]
- name: H2
  base_bounds:
    x: *id001
    y: *id002
    z: *id003
    a: *id004
    b: *id005
- name: H3
  base_bounds:
    x: *id001
    y: *id002
    z: *id003
    a: *id004
    b: *id005
workpieces:
- name: X07
  desired_pose: [0.0, 0.0, 0.3, 0.0, 0.0, 0.0]
  anchors:
  - pose: [0.15, 0.2, 0.0, 0.0, 0.0, 0.0]
    conical: true
  - pose: [0.13, -0.22, 0.0, 0.0, 0.0, 0.0]
    conical: true
  - pose: [-0.26, 0.0, 0.0, 0.0, 0.0, 0.0]
    conical: true
  pose_bounds:
    x: &id006 [-0.1, 0.1]
    y: &id007 [-0.1, 0.1]
    z: &id008 [0.2, 0.4]
    a: &id009 [-0.2, 0.2]
    b: &id010 [-0.2, 0.2]
    g: &id011 [-0.3, 0.3]
  mesh: x07.stl
- name: X82
  desired_pose: [0.0, 0.0, 0.3, 0.0, 0.0, 0.0]
  anchors:
  - pose: [0.17, 0.21, 0.0, 0.0, 0.0, 0.0]
    conical: true
  - pose: [0.14, -0.23, 0.01, 0.0, 0.0, 0.0]
    conical: true
  - pose: [-0.28, 0.03, -0.01, 0.0, 0.0, 0.0]
    conical: true
  pose_bounds:
    x: *id006
    y: *id007
    z: *id008
    a: *id009
    b: *id010
    g: *id011
  mesh: x82.stl
weights: {orientation: 0.1, workpiece: 1.0}
constraints:
  min_base_distance: 0.28
  collisions: {min_distance: 0.001}
solver: {starts: 1, seed: 0, max_iterations: 500}
