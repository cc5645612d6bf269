# @package _global_
# The test suite's profile: the tiny preset (4 scans per set), filters x 0.125, one epoch.
experiment_name: tiny
model_width: 0.125
data:
  preset: tiny
trainer:
  max_epochs: 1
