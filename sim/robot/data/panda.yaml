# Franka Emika Panda (FER) 7-DoF arm: the numbers the project's robot model is built from.
# Copied (not read at run time) from the project research note data/panda.yaml, which gathered
# them from the sources below. Units: m, rad, kg, kg*m^2, rad/s, rad/s^2, rad/s^3, Nm, Nm/s.
# Entries marked `assumed: true` are NOT published values; they were chosen for this project.

sources:
  fci_spec: >-
    Franka Control Interface docs, 'Robot and interface specifications', Limits for Panda and
    Denavit-Hartenberg parameters (Craig convention), https://frankaemika.github.io/docs/control_parameters.html
    (frankaemika/docs source/control-parameters-joint-panda.csv @ cda9283a, source/dh-parameters.csv @ 2a134dd3)
  gaz2019: >-
    C. Gaz, M. Cognetti, A. Oliva, P. Robuffo Giordano, A. De Luca, Dynamic Identification of the
    Franka Emika Panda Robot With Retrieval of Feasible Parameters Using Penalty-Based Optimization,
    IEEE RA-L 4(4):4147-4154, 2019, doi:10.1109/LRA.2019.2931248; public code
    marcocognetti/FrankaEmikaPandaDynModel (matlab/ConvertDynPars2VREP/DynPars2VREP.m @ 04d453de,
    matlab/dyn_model_panda/get_FrictionTorque.m @ 371fa13e)
  franka_ros: >-
    frankaemika/franka_ros franka_description: robots/common/inertial.yaml @ b2a62ff6 (Gaz values),
    robots/panda/joint_limits.yaml @ bedad2f0, robots/common/franka_arm.xacro @ bd1d38e5

# Modified DH (Craig): T_{i-1,i} = RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(theta_i) TransZ(d_i).
# Row i holds (a_{i-1}, alpha_{i-1}, d_i). Source: fci_spec (identical in gaz2019 Load_Franka_DH.m).
dh_modified:
  source: fci_spec
  rows:
    - {joint: 1, a: 0.0,     d: 0.333, alpha: 0.0}
    - {joint: 2, a: 0.0,     d: 0.0,   alpha: -1.570796326794897}
    - {joint: 3, a: 0.0,     d: 0.316, alpha: 1.570796326794897}
    - {joint: 4, a: 0.0825,  d: 0.0,   alpha: 1.570796326794897}
    - {joint: 5, a: -0.0825, d: 0.384, alpha: -1.570796326794897}
    - {joint: 6, a: 0.0,     d: 0.0,   alpha: 1.570796326794897}
    - {joint: 7, a: 0.088,   d: 0.0,   alpha: 1.570796326794897}
  flange: {a: 0.0, d: 0.107, alpha: 0.0}

# franka_ros franka_arm.xacro joint origins (parent -> child, xyz then rpy). Equivalent to the DH
# rows above (tests check that the generated URDF reproduces them). Source: franka_ros.
urdf_joint_origins:
  source: franka_ros
  rows:
    - {joint: panda_joint1, xyz: [0.0, 0.0, 0.333],     rpy: [0.0, 0.0, 0.0]}
    - {joint: panda_joint2, xyz: [0.0, 0.0, 0.0],       rpy: [-1.570796326794897, 0.0, 0.0]}
    - {joint: panda_joint3, xyz: [0.0, -0.316, 0.0],    rpy: [1.570796326794897, 0.0, 0.0]}
    - {joint: panda_joint4, xyz: [0.0825, 0.0, 0.0],    rpy: [1.570796326794897, 0.0, 0.0]}
    - {joint: panda_joint5, xyz: [-0.0825, 0.384, 0.0], rpy: [-1.570796326794897, 0.0, 0.0]}
    - {joint: panda_joint6, xyz: [0.0, 0.0, 0.0],       rpy: [1.570796326794897, 0.0, 0.0]}
    - {joint: panda_joint7, xyz: [0.088, 0.0, 0.0],     rpy: [1.570796326794897, 0.0, 0.0]}
    - {joint: panda_joint8, xyz: [0.0, 0.0, 0.107],     rpy: [0.0, 0.0, 0.0]}

# Joint limits, Panda/FER (not FR3). Source: fci_spec control-parameters-joint-panda.csv;
# lower/upper/velocity/effort also match franka_ros joint_limits.yaml. effort_rate in Nm/s.
joints:
  source: fci_spec
  rows:
    - {name: panda_joint1, lower: -2.8973, upper: 2.8973,  velocity: 2.1750, acceleration: 15.0, jerk: 7500.0,  effort: 87.0, effort_rate: 1000.0}
    - {name: panda_joint2, lower: -1.7628, upper: 1.7628,  velocity: 2.1750, acceleration: 7.5,  jerk: 3750.0,  effort: 87.0, effort_rate: 1000.0}
    - {name: panda_joint3, lower: -2.8973, upper: 2.8973,  velocity: 2.1750, acceleration: 10.0, jerk: 5000.0,  effort: 87.0, effort_rate: 1000.0}
    - {name: panda_joint4, lower: -3.0718, upper: -0.0698, velocity: 2.1750, acceleration: 12.5, jerk: 6250.0,  effort: 87.0, effort_rate: 1000.0}
    - {name: panda_joint5, lower: -2.8973, upper: 2.8973,  velocity: 2.6100, acceleration: 15.0, jerk: 7500.0,  effort: 12.0, effort_rate: 1000.0}
    - {name: panda_joint6, lower: -0.0175, upper: 3.7525,  velocity: 2.6100, acceleration: 20.0, jerk: 10000.0, effort: 12.0, effort_rate: 1000.0}
    - {name: panda_joint7, lower: -2.8973, upper: 2.8973,  velocity: 2.6100, acceleration: 20.0, jerk: 10000.0, effort: 12.0, effort_rate: 1000.0}

# The "ready" pose of libfranka's examples / franka_ros (elbow up, flange pointing down).
home:
  source: franka_ros
  q: [0.0, -0.7853981633974483, 0.0, -2.356194490192345, 0.0, 1.5707963267948966, 0.7853981633974483]

# Link inertials: mass [kg]; com [m] in the link frame (= modified-DH frame N, link7 = joint-7
# frame, not the flange); inertia [kg*m^2] about the COM, axes parallel to the link frame.
# Links 1-7: gaz2019 as adopted in franka_ros inertial.yaml (number-for-number equal to
# DynPars2VREP.m except link1 com z: gaz2019 code gives 0, franka_ros -0.04762; this project
# takes franka_ros' -0.04762 because it lies inside link 1's body; with a fixed or translating base
# link1's com z and ixx/iyy/ixz/iyz do not affect the joint torques).
links:
  source: gaz2019
  rows:
    - name: panda_link1
      mass: 4.970684
      com: [0.003875, 0.002081, -0.04762]
      inertia: {ixx: 0.70337, ixy: -0.000139, ixz: 0.006772, iyy: 0.70661, iyz: 0.019169, izz: 0.009117}
    - name: panda_link2
      mass: 0.646926
      com: [-0.003141, -0.02872, 0.003495]
      inertia: {ixx: 0.007962, ixy: -0.003925, ixz: 0.010254, iyy: 0.02811, iyz: 0.000704, izz: 0.025995}
    - name: panda_link3
      mass: 3.228604
      com: [0.027518, 0.039252, -0.066502]
      inertia: {ixx: 0.037242, ixy: -0.004761, ixz: -0.011396, iyy: 0.036155, iyz: -0.012805, izz: 0.01083}
    - name: panda_link4
      mass: 3.587895
      com: [-0.05317, 0.104419, 0.027454]
      inertia: {ixx: 0.025853, ixy: 0.007796, ixz: -0.001332, iyy: 0.019552, iyz: 0.008641, izz: 0.028323}
    - name: panda_link5
      mass: 1.225946
      com: [-0.011953, 0.041065, -0.038437]
      inertia: {ixx: 0.035549, ixy: -0.002117, ixz: -0.004037, iyy: 0.029474, iyz: 0.000229, izz: 0.008627}
    - name: panda_link6
      mass: 1.666555
      com: [0.060149, -0.014117, -0.010517]
      inertia: {ixx: 0.001964, ixy: 0.000109, ixz: -0.001158, iyy: 0.004354, iyz: 0.000341, izz: 0.005433}
    - name: panda_link7
      mass: 0.735522
      com: [0.010517, -0.004252, 0.061597]
      inertia: {ixx: 0.012516, ixy: -0.000428, ixz: -0.001196, iyy: 0.010027, iyz: -0.000741, izz: 0.004815}

# Base link: franka_ros inertial.yaml only, provenance not stated there (unverified). Irrelevant for
# the joint torques of a fixed or translating base.
base_link:
  source: franka_ros
  unverified: true
  name: panda_link0
  mass: 0.629769
  com: [-0.041018, -0.00014, 0.049974]
  inertia: {ixx: 0.00315, ixy: 8.2904e-07, ixz: 0.00015, iyy: 0.00388, iyz: 8.2299e-06, izz: 0.004285}

# Joint friction, gaz2019 get_FrictionTorque.m, per joint i:
#   tau_f = phi1/(1+exp(-phi2*(qd+phi3))) - phi1/(1+exp(-phi2*phi3))   [Nm], qd in rad/s
# Not expressible in URDF; RobotModel.friction_torques evaluates it.
friction:
  source: gaz2019
  phi1: [0.54615, 0.87224, 0.64068, 1.2794, 0.83904, 0.30301, 0.56489]
  phi2: [5.1181, 9.0657, 10.136, 5.5903, 8.3469, 17.133, 10.336]
  phi3: [0.039533, 0.025882, -0.04607, 0.036194, 0.026226, -0.021047, 0.0035526]

# Robot-side (female) part of the pneumatic tool changer, mounted on the flange. The thesis
# (2.1.2, Fig. 2.4, Fig. 2.10) names no model, so size and mass are ASSUMED (typical of a
# small pneumatic changer for a 3 kg payload). Its mating face is the tool frame.
tool_changer:
  assumed: true
  radius: 0.035        # m
  height: 0.030        # m, flange face -> mating face along the flange z axis
  mass: 0.30           # kg, uniform solid cylinder

# Simple collision/visual shapes, ASSUMED (hand-fitted to the Panda's outline, not published).
# In each link's frame; capsule/cylinder run from `from` to `to` with `radius`; colour is a key of
# `colours`.
colours:
  white: [0.94, 0.94, 0.92, 1.0]
  dark: [0.22, 0.22, 0.24, 1.0]
  steel: [0.62, 0.64, 0.68, 1.0]
shapes:
  assumed: true
  links:
    panda_link0:
      - {kind: cylinder, from: [-0.02, 0.0, 0.0], to: [-0.02, 0.0, 0.14], radius: 0.09, colour: white}
    panda_link1:
      - {kind: capsule, from: [0.0, 0.0, -0.19], to: [0.0, 0.0, -0.02], radius: 0.06, colour: white}
    panda_link2:
      - {kind: cylinder, from: [0.0, 0.0, -0.06], to: [0.0, 0.0, 0.06], radius: 0.062, colour: dark}
      - {kind: capsule, from: [0.0, -0.02, 0.0], to: [0.0, -0.19, 0.0], radius: 0.06, colour: white}
    panda_link3:
      - {kind: capsule, from: [0.0, 0.0, -0.11], to: [0.0, 0.0, 0.0], radius: 0.06, colour: white}
      - {kind: capsule, from: [0.0, 0.0, 0.0], to: [0.0825, 0.0, 0.0], radius: 0.055, colour: white}
    panda_link4:
      - {kind: cylinder, from: [0.0, 0.0, -0.06], to: [0.0, 0.0, 0.06], radius: 0.062, colour: dark}
      - {kind: capsule, from: [0.0, 0.02, 0.0], to: [-0.02, 0.10, 0.0], radius: 0.055, colour: white}
    panda_link5:
      - {kind: capsule, from: [0.0825, 0.0, -0.26], to: [0.0, 0.0, -0.20], radius: 0.05, colour: white}
      - {kind: capsule, from: [0.0, 0.0, -0.20], to: [0.0, 0.0, -0.12], radius: 0.05, colour: white}
    panda_link6:
      - {kind: cylinder, from: [0.0, 0.0, -0.055], to: [0.0, 0.0, 0.055], radius: 0.055, colour: dark}
      - {kind: capsule, from: [0.02, 0.0, 0.0], to: [0.088, 0.0, 0.0], radius: 0.045, colour: white}
    panda_link7:
      - {kind: cylinder, from: [0.0, 0.0, -0.04], to: [0.0, 0.0, 0.085], radius: 0.045, colour: dark}
      - {kind: cylinder, from: [0.0, 0.0, 0.085], to: [0.0, 0.0, 0.104], radius: 0.04, colour: steel}
