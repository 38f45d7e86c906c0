# A parameter study of the paper scenario (uav-formation sweep, docs/sweep.md):
#   uav-formation sweep config/studies/paper_kappa.yaml --out runs/studies/paper_kappa
# 3 x 2 grid points x 2 variants = 12 in-process runs of the 12-s mission (well under a minute on 2 cores).
name: paper-kappa
base: ../paper.yaml                      # paths are read from this file's folder
variants: [ref_pd, proposed]             # proposed: the tuned file of paper.yaml's tuned: key
grid:
  consensus.kappa: [2, 5, 10]
  reference_ctrl.kp: [1, 3]
