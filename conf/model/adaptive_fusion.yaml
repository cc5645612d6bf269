# @package _global_
# Adaptive fusion: a gate on the members' pool5 weights their probabilities; only the gate trains.
# Members: conf/members/paper.yaml (vgg on depth, vgg_hcc_rwmp on reflectance, this fold).
defaults:
  - /members@model.members: paper
model:
  name: adaptive_fusion
  # What the gate learns from (docs/models.md): train (the members' own training scans, the
  # paper's recipe), val (the validation set: members trained with data.val_split=set) or oof
  # (out-of-fold probabilities: copies of each member cross-fitted over gate_folds groups of
  # the training sets)
  gate_data: train
  gate_folds: 2
  gate_views: 1            # views of each gate scan: itself, then random flips and shifts
data:
  modality: both
