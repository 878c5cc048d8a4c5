# The UR5 world of ur5.yaml seen through real lenses: both cameras distort (Brown-Conrady,
# OpenCV's k1, k2, p1, p2), the MuJoCo render is remapped (cv::remap) before AprilTag detection.
# A barrel lens of k1 = -0.2 moves the image corners by about 15 px, the marker a few px.
#   dvs collect scenarios/ur5_lens.yaml --samples 100 --out lens.jsonl --truth-out lens_truth.json
#   dvs learn --data lens.jsonl --out lens_model.json            # --lens auto finds and fits it
#   dvs eval --model lens_model.json --data lens_test.jsonl
#   dvs run scenarios/ur5_lens.yaml --out out/lens     # servo to joint targets through the lenses
name: ur5_lens
description: "UR5, two 640x480 cameras with barrel lenses, 3-tag marker cube"
seed: 11
world:
  robot: ur5
  marker: {cube_size: 0.09, tag_size: 0.075, ids: [0, 1, 2], faces: [front, right, up]}
  cameras:
    - {name: left, position: [1.745, -0.735, 1.052], look_at: [0.419, -0.199, 0.335], fovy: 30, width: 640, height: 480,
       distortion: [-0.2, 0.05, 0.0008, -0.0005]}
    - {name: right, position: [1.779, 0.243, 1.052], look_at: [0.419, -0.199, 0.335], fovy: 30, width: 640, height: 480,
       distortion: [-0.17, 0.03, -0.0004, 0.0006]}
collect: {samples: 100, babble_rad: 0.3}
learn: {method: dvs, test_samples: 30, lens: auto}
# Targets given as joints: each model predicts where the corners will be, lens and all.
# calibrated-visp knows the lenses from its calibration (undistorting the detections) but has
# 1% focal, 3 px, 5 mm, 0.5 deg calibration errors and nominal kinematics.
servo:
  trials: 20
  controllers: [learned-jacobian, calibrated-visp]
  tolerance_px: 1.0
  settle_steps: 5
  max_steps: 150
  dt: 0.1
  gain: 3.0
  targets: {sigma_rad: 0.25, min_visible: 8, given_as: joints}
  calibration: {kind: errors, focal_pct: 1, principal_px: 3, extrinsic_mm: 5, extrinsic_deg: 0.5, kinematics: nominal, marker: nominal}
