# The learner over many datasets (issue 7): every shipped arm, four setups of marker and cameras,
# three noise levels and 8 seeds, 288 synthetic datasets in all. Each is learned from 50 babbled
# samples and judged on 100 held-out ones, as a ratio to the true model's error on the same
# detections (1 = the noise floor; the issue asks for 1.10 or less in every dataset). Run it
# before and after a change to the learner, and compare the two sweep.csv files row by row.
#   dvs sweep scenarios/learner.yaml --out out/learner
name: learner
description: "The learner on UR5, xArm 6 and Baxter: one tag seen by one or two cameras, a marker cube, scattered features"
seed: 1
sweep:
  robots: [ur5, xarm6, baxter]
  setups:
    - {marker: tag, cameras: 1}     # the 4 corners of one AprilTag, in the samples that see it
    - {marker: tag, cameras: 2}
    - {marker: cube, cameras: 2}    # three tags on a cube's faces, 12 corners
    - {marker: cloud, cameras: 2}   # 12 features scattered in a 4 cm cube
  noise_px: [0.1, 0.3, 1.0]
  seeds: 8
  train_samples: 50
  test_samples: 100
  world: {drop_rate: 0.05, babble_rad: 0.3}
  # each dataset learned from its true model too: above 1.10x from there as well means that its
  # samples do not determine the model better, whatever the learner's starts (about doubles the time)
  truth_start: true
