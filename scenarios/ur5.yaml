# UR5 seen by two cameras, a marker cube with three tag36h11 tags on the flange.
# dvs collect scenarios/ur5.yaml --samples 50 --out ur5.jsonl --images ur5_images
name: ur5
description: "UR5 (ur_kin DH with per-link deviations), two 640x480 cameras, 3-tag marker cube"
seed: 7
world:
  robot: ur5
  marker: {cube_size: 0.09, tag_size: 0.075, ids: [0, 1, 2], faces: [front, right, up]}
  cameras:
    - {name: left, position: [1.745, -0.735, 1.052], look_at: [0.419, -0.199, 0.335], fovy: 30, width: 640, height: 480}
    - {name: right, position: [1.779, 0.243, 1.052], look_at: [0.419, -0.199, 0.335], fovy: 30, width: 640, height: 480}
collect: {samples: 50, babble_rad: 0.3}
