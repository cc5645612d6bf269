# @package _global_
# The quick profile: a whole table on a 2-core CPU in about half an hour. A smoke test of the
# pipeline (the `quick` preset of 20 scans per set, filters x 0.125, at most 5 epochs, lr 1e-3),
# not the paper's protocol; the tables' titles say so.
experiment_name: quick
model_width: 0.125
data:
  preset: quick
trainer:
  max_epochs: 5
optim:
  lr: 1.0e-3
callbacks:
  rotation:
    step_deg: 90
