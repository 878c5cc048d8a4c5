# xArm 6 seen by two cameras, a marker cube with three tag36h11 tags on the flange.
# dvs collect scenarios/xarm6.yaml --samples 50 --out xarm6.jsonl --images xarm6_images
name: xarm6
description: "UFactory xArm 6 (manual DH with per-link deviations), two 640x480 cameras, 3-tag marker cube"
seed: 11
world:
  robot: xarm6
  marker: {cube_size: 0.09, tag_size: 0.075, ids: [3, 4, 5], faces: [front, right, up]}
  cameras:
    - {name: left, position: [1.548, -0.872, 1.304], look_at: [0.426, 0.011, 0.582], fovy: 30, width: 640, height: 480}
    - {name: right, position: [1.853, 0.055, 1.304], look_at: [0.426, 0.011, 0.582], fovy: 30, width: 640, height: 480}
collect: {samples: 50, babble_rad: 0.3}
