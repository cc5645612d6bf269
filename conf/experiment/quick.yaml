# @package _global_
# The quick profile: the uni-modal table on a 2-core CPU in about two hours. Not the paper's
# protocol (the `quick` preset of 20 scans per set, filters x 0.5, at most 8 epochs, lr 1e-3);
# the tables' titles say so. Narrower or shorter (filters x 0.125 for 5 epochs until simulator
# v3; x 0.25 for 10: vgg on depth 90.8 %) left the CNNs at or below the SVM baselines.
experiment_name: quick
model_width: 0.5
data:
  preset: quick
trainer:
  max_epochs: 8
optim:
  lr: 1.0e-3
callbacks:
  rotation:
    step_deg: 90
