# @package _global_
# The paper's protocol: the full 34,200-scan distribution, full width, SGD lr 1e-4, early
# stopping on val loss with patience 10, and only a generous safety cap on epochs. On a 2-core
# CPU a table of it takes weeks (`reproduce` estimates it before it starts).
experiment_name: paper
data:
  preset: full
trainer:
  max_epochs: 300
# The paper's gate: trained on the members' training scans, each once and as it is, with
# nothing pulling or shrinking its weights to even ones nor leaning them by the members'
# typicality (the profile's own choice: a lookup, left out of every other model's config key)
gate_by_model:
  adaptive_fusion:
    data: train
    views: 1
    corrupt: null
    prior: 0.0
    typicality: 0.0
    input: pool5
    shrink: 1.0
callbacks:
  early_stopping:
    patience: 10
  # The profiles that draw the paper's figures write their data when each run is tested:
  # the rotation curve at 96 angles (3.75 deg, eight per 30 deg ripple of pool5's columns)
  # into metrics.json, and Grad-CAM's sums and rotated examples into gradcam.json.
  rotation:
    step_deg: 3.75
