# The paper's Fig. 3a-c: learn a model in one world, change the world, re-learn only the changed
# module from a few new samples, and measure the reconstruction error on held-out samples of the
# changed world next to the true model's error on the same samples (the noise floor). Two curves:
# the new samples babbled at random (the paper's measure), and planned by the system with the old
# model from 40 babbled configurations (the most informative for the changed module first).
#   dvs adapt scenarios/adaptation.yaml --out out/adaptation
name: adaptation
description: "Online adaptation after a moved, added or refocused camera, a new marker, changed links"
seed: 1
adaptation:
  robots: [ur5, xarm6]
  changes: [camera_moved, camera_added, camera_refocused, marker_swapped, kinematics_changed]
  new_samples: [0, 1, 2, 3, 5, 10, 15, 20, 25]
  seeds: 5
  train_samples: 50
  test_samples: 100
  world: {cameras: 2, features: 12, noise_px: 0.3, drop_rate: 0.05, babble_rad: 0.3}
  sampling: [random, planned]
  candidates: 40
  # a moved camera's shift and turn, times this (5: a camera knocked over and set up again)
  bump_scale: 1
