# Durable servoing (issue 8): one UR5 task of 40 trials during which the world changes five
# times. The durable controller watches its own prediction error, re-learns only the changed
# module online and keeps servoing; beside it, the same learned model without adaptation, ViSP
# with the calibration made before the changes, and Broyden's uncalibrated servo. Targets are
# given as joints: each model-based controller predicts their pixels with its own model. The
# camera is bumped and the other refocused in the middle of a trial, after its 8th control
# step; the other changes happen between trials.
name: durable
description: "Durable servoing: a camera bumped, a camera added, a camera refocused, the marker swapped, the links changed, during one 40-trial UR5 task"
seed: 3
world:
  robot: ur5
  marker: {cube_size: 0.07, tag_size: 0.058, ids: [0, 1, 2], faces: [front, right, up]}
  cameras:
    - {name: left, position: [1.496, -0.634, 0.918], look_at: [0.419, -0.199, 0.335], fovy: 30, width: 640, height: 480}
    - {name: right, position: [1.524, 0.160, 0.918], look_at: [0.419, -0.199, 0.335], fovy: 30, width: 640, height: 480}
collect: {samples: 50, babble_rad: 0.3}
learn: {method: dvs, test_samples: 30}
servo:
  trials: 40
  controllers: [durable, learned-jacobian, calibrated-visp, broyden]
  tolerance_px: 1.0
  settle_steps: 5
  max_steps: 150
  dt: 0.1
  gain: 3.0
  targets: {sigma_rad: 0.25, min_visible: 8, given_as: joints}
  calibration: {kind: exact}
events:
  - at: {trial: 5, step: 8}
    bump_camera: {camera: left, translation_mm: [15, -10, 5], rotation_deg: [1.0, -1.5, 0.5]}
  - at: {trial: 12}
    add_camera: {name: top, position: [1.55, -0.25, 1.45], look_at: [0.419, -0.199, 0.335], fovy: 32, width: 640, height: 480}
  - at: {trial: 19, step: 8}
    refocus_camera: {camera: right, focal_pct: 6, principal_px: [5, -4]}
  - at: {trial: 26}
    swap_marker: {cube_size: 0.07, tag_size: 0.05, ids: [3, 4, 5], faces: [front, right, up], offset: [0.01, 0, 0.04]}
  - at: {trial: 33}
    change_kinematics: {random_mm: 2, tool_mm: 30}
