# @package _global_
# Softmax average of two trained uni-modal models of this fold (nothing is trained).
# Members: conf/members/paper.yaml (vgg on depth, vgg_hcc_rwmp on reflectance, this fold).
defaults:
  - /members@model.members: paper
model:
  name: softmax_average
data:
  modality: both
