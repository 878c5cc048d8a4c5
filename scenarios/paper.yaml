# The paper's evaluation in one command (Gothoskar et al., DURableVS, ICRA 2022):
#   dvs run scenarios/paper.yaml --out runs/paper       (about 30 minutes on 2 cores)
# Table II: NN1-NN4, DVS-NoFull, DVS-OnlyFull and DVS trained on 50, 75 and 100 babbling
# samples of the simulated UR5, xArm 6 and Baxter (MuJoCo + AprilTag), judged on 100
# held-out samples beside the noise floor (the true model on the same samples), 5 seeds;
# the data-efficiency figure (10 to 200 samples, UR5); Table III (dvs bench); Fig. 3a-c (online
# adaptation, adaptation.yaml, as `dvs adapt` runs it); Fig. 3d (the servo comparison with
# calibrated ViSP). Recorded datasets of a real robot can be listed
# as environments too: {name: my-robot, train: train.jsonl, test: test.jsonl}.
name: paper
description: "Table II, the data-efficiency figure, Table III and Fig. 3a-d of the DURableVS paper"
seed: 1
paper:
  environments:
    - {name: ur5, scenario: ur5.yaml}
    - {name: xarm6, scenario: xarm6.yaml}
    - {name: baxter, scenario: baxter.yaml}
  samples: [50, 75, 100]
  test_samples: 100
  seeds: 5
  methods: [nn1, nn2, nn3, nn4, dvs-nofull, dvs-onlyfull, dvs]
  efficiency: {environment: ur5, samples: [10, 20, 50, 100, 200], seeds: 1}
  table3: true
  adaptation: adaptation.yaml
  fig3d: paper_fig3d.yaml
