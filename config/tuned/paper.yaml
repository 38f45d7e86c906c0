# Tuned parameters for `--variant proposed` (uav-formation tune).
# Made by: uav-formation tune --config config/paper.yaml --optimizer aasca-robust --budget 1200 --seed 1 --out config/tuned/paper.yaml --quiet
params:
  consensus.kappa: 4.340182475784639
  reference_ctrl.kp: 3.007152618465612
  reference_ctrl.kd: 3.2862268596977677
  reference_ctrl.limit_margin: 0.30399766152007257
  vehicle.gains.k1_pos: 0.6249798271260864
  vehicle.gains.k2_pos: 1.8633944646431175
  reference_ctrl.weights:
  - 0.10016703783378962
  - 0.10016703783378962
  - 0.10016703783378962
  - 0.1033061188473706
  - 0.1033061188473706
  - 0.1033061188473706
tuning:
  objective: 6.522561545327401
  ref_pd_objective: 9.373697004747102
  optimizer: aasca-robust
  budget: 1200
  rollouts: 1200
  seed: 1
  pop_size: 20
  configs:
  - config/paper.yaml
  wall_s: 107.3
  date: '2026-12-13'
  space:
    consensus.kappa:
    - 1.0
    - 20.0
    - log
    reference_ctrl.kp:
    - 0.5
    - 12.0
    - log
    reference_ctrl.kd:
    - 0.5
    - 12.0
    - log
    reference_ctrl.weights.translation:
    - 0.1
    - 10.0
    - log
    reference_ctrl.weights.rotation:
    - 0.1
    - 10.0
    - log
    reference_ctrl.limit_margin:
    - 0.05
    - 0.6
    - linear
    vehicle.gains.k1_pos:
    - 0.3
    - 3.0
    - log
    vehicle.gains.k2_pos:
    - 0.3
    - 3.0
    - log
