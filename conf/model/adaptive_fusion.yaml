# @package _global_
# Adaptive fusion: a gate on the members' pool5 weights their probabilities; only the gate trains.
# Members: conf/members/paper.yaml (vgg on depth, vgg_hcc_rwmp on reflectance, this fold).
defaults:
  - /members@model.members: paper
model:
  name: adaptive_fusion
data:
  modality: both
