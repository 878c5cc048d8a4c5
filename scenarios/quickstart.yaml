# The quick start: a UR5 seen by two cameras, 50 babbling samples, learn the model with no
# calibration, then servo 10 random targets with each controller and write a report.
#   dvs run scenarios/quickstart.yaml --out runs/quickstart    (then open runs/quickstart/report.html)
name: quickstart
description: "UR5, two cameras, 50 samples: learn, then servo with the learned model (in ViSP) against calibrated ViSP"
seed: 7
world:
  robot: ur5
  marker: {cube_size: 0.07, tag_size: 0.058, ids: [0, 1, 2], faces: [front, right, up]}
  cameras:
    - {name: left, position: [1.496, -0.634, 0.918], look_at: [0.419, -0.199, 0.335], fovy: 30, width: 640, height: 480}
    - {name: right, position: [1.524, 0.160, 0.918], look_at: [0.419, -0.199, 0.335], fovy: 30, width: 640, height: 480}
collect: {samples: 50, babble_rad: 0.3}
learn: {method: dvs, test_samples: 20}
servo:
  trials: 10
  controllers: [learned-jacobian, calibrated-visp, learned-inference, broyden]
  tolerance_px: 1.0
  settle_steps: 5
  max_steps: 150
  dt: 0.1
  gain: 3.0
  targets: {sigma_rad: 0.2, min_visible: 8}
  # A realistic calibration: 1% focal, 3 px principal point, 5 mm / 0.5 deg camera pose, datasheet DH.
  calibration: {kind: errors, focal_pct: 1, principal_px: 3, extrinsic_mm: 5, extrinsic_deg: 0.5, kinematics: nominal, marker: nominal}
