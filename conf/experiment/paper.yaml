# @package _global_
# The paper's protocol: the full 34,200-scan distribution, full width, SGD lr 1e-4, early
# stopping on val loss with patience 10, and only a generous safety cap on epochs. On a 2-core
# CPU a table of it takes days (`reproduce` estimates it before it starts).
experiment_name: paper
data:
  preset: full
trainer:
  max_epochs: 300
callbacks:
  early_stopping:
    patience: 10
