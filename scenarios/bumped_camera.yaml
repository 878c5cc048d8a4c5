# A camera is bumped after calibration: the 'left' camera moves 1.5 cm and turns 1.5 degrees.
# Calibrated ViSP keeps its now-stale hand-eye calibration; the learned model is learned from
# 50 samples taken after the bump (no calibration at all). Two ways to give the targets:
#   pixel-targets: the target's detections. IBVS closes the loop on the image, so even a stale
#                  calibration reaches them (only its Jacobian is wrong): both converge.
#   joint-targets: a taught target configuration; each controller predicts the target pixels
#                  with its own model. The stale calibration predicts them in the wrong place,
#                  so calibrated ViSP settles pixels away from the real target; the model
#                  learned after the bump predicts them right.
#   dvs run scenarios/bumped_camera.yaml --out runs/bumped_camera
name: bumped_camera
description: "Calibrated once, then camera 'left' is bumped by 1.5 cm / 1.5 deg; learned from 50 samples after the bump"
seed: 5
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
  gain: 3.0
  targets: {sigma_rad: 0.25, min_visible: 8}
  calibration: {kind: exact}   # a perfect calibration... of the camera before the bump
events:
  - at: after_calibration
    bump_camera: {camera: left, translation_mm: [12, -9, 0], rotation_deg: [0.9, 1.2, 0]}
variants:
  - name: pixel-targets
  - name: joint-targets
    servo: {targets: {sigma_rad: 0.25, min_visible: 8, given_as: joints}}
