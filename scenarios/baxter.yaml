# Baxter's left arm (7 joints) on a pedestal, two cameras, a 3-tag marker cube on the flange.
# dvs collect scenarios/baxter.yaml --samples 50 --out baxter.jsonl --images baxter_images
name: baxter
description: "Baxter left arm (Ju, Yang & Ma DH with per-link deviations), two 640x480 cameras, 3-tag marker cube"
seed: 13
world:
  robot: baxter
  marker: {cube_size: 0.09, tag_size: 0.075, ids: [6, 7, 8], faces: [front, right, up]}
  cameras:
    - {name: left, position: [1.948, 0.950, 1.744], look_at: [0.482, 0.555, 0.979], fovy: 30, width: 640, height: 480}
    - {name: right, position: [1.554, 1.630, 1.744], look_at: [0.482, 0.555, 0.979], fovy: 30, width: 640, height: 480}
collect: {samples: 50, babble_rad: 0.3}
