# The quick variant of paper.yaml (one robot, one seed; under 3 minutes; run by ctest as
# tests/cli/paper_quick.sh): dvs run scenarios/paper_quick.yaml --out runs/paper_quick
name: paper_quick
description: "Table II for the simulated UR5 at 50 samples, one seed"
seed: 1
paper:
  environments:
    - {name: ur5, scenario: ur5.yaml}
  samples: [50]
  test_samples: 100
  seeds: 1
  methods: [nn1, nn2, nn3, nn4, dvs-nofull, dvs-onlyfull, dvs]
  table3: false
