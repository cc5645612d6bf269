# @package _global_
# The quick profile: a whole table on a 2-core CPU in about an hour. A smoke test of the
# pipeline (the `quick` preset of 20 scans per set, filters x 0.25, at most 10 epochs, lr 1e-3),
# not the paper's protocol; the tables' titles say so. Filters x 0.125 for 5 epochs (v1-v3's
# profile) left the CNNs below the hand-engineered baselines on simulator v3.
experiment_name: quick
model_width: 0.25
data:
  preset: quick
trainer:
  max_epochs: 10
optim:
  lr: 1.0e-3
callbacks:
  rotation:
    step_deg: 90
