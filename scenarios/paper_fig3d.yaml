# Fig. 3d as paper.yaml runs it: servo_vs_visp.yaml with 20 targets per variant instead of 50
# (the whole paper reproduction must fit in 30 minutes); see servo_vs_visp.yaml.
name: paper_fig3d
description: "Fig. 3d for paper.yaml: learned-jacobian vs calibrated ViSP, 20 random targets, UR5 and xArm 6"
seed: 3
world:
  robot: ur5
  marker: {cube_size: 0.07, tag_size: 0.058, ids: [0, 1, 2], faces: [front, right, up]}
  cameras:
    - {name: left, position: [1.496, -0.634, 0.918], look_at: [0.419, -0.199, 0.335], fovy: 30, width: 640, height: 480}
    - {name: right, position: [1.524, 0.160, 0.918], look_at: [0.419, -0.199, 0.335], fovy: 30, width: 640, height: 480}
collect: {samples: 50, babble_rad: 0.3}
learn: {method: dvs, test_samples: 20}
servo:
  trials: 20
  controllers: [learned-jacobian, calibrated-visp]
  tolerance_px: 1.0
  settle_steps: 5
  max_steps: 150
  dt: 0.1
  gain: 3.0
  targets: {sigma_rad: 0.25, min_visible: 8}
  calibration: {kind: errors, focal_pct: 1, principal_px: 3, extrinsic_mm: 5, extrinsic_deg: 0.5, kinematics: nominal, marker: nominal}
variants:
  - name: ur5
  - name: ur5-exact-calibration
    servo: {calibration: {kind: exact}}
  - name: xarm6
    world: &xarm6
      robot: xarm6
      marker: {cube_size: 0.07, tag_size: 0.058, ids: [3, 4, 5], faces: [front, right, up]}
      cameras:
        - {name: left, position: [1.338, -0.707, 1.168], look_at: [0.426, 0.011, 0.582], fovy: 30, width: 640, height: 480}
        - {name: right, position: [1.586, 0.047, 1.168], look_at: [0.426, 0.011, 0.582], fovy: 30, width: 640, height: 480}
  - name: xarm6-exact-calibration
    world: *xarm6
    servo: {calibration: {kind: exact}}
  - name: ur5-joint-targets
    servo: {targets: {sigma_rad: 0.25, min_visible: 8, given_as: joints}}
  - name: xarm6-joint-targets
    world: *xarm6
    servo: {targets: {sigma_rad: 0.25, min_visible: 8, given_as: joints}}
