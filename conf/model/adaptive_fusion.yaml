# @package _global_
# Adaptive fusion: a gate on the members' pool5 weights their probabilities; only the gate trains.
# Members: conf/members/paper.yaml (vgg on depth, vgg_hcc_rwmp on reflectance, this fold).
defaults:
  - /members@model.members: paper
model:
  name: adaptive_fusion
  # What the gate learns from (docs/models.md): train (the members' own training scans, the
  # paper's), val (the validation set: members trained with data.val_split=set) or oof
  # (out-of-fold probabilities of copies of each member cross-fitted over gate_folds groups
  # of the training sets); a profile may set its own (gate_by_model, a lookup)
  gate_data: ${oc.select:gate_by_model.adaptive_fusion.data,train}
  gate_folds: 2
  # views of each gate scan: itself, then random flips and shifts, each corrupted by gate_corrupt
  # (a data.augment spec, drawn per scan; null: none): scans the members never fitted, where
  # one of them may fail. 3 views and this corruption chosen on the development world
  # (docs/models.md); the paper's gate: 1 view, none
  gate_views: ${oc.select:gate_by_model.adaptive_fusion.views,3}
  gate_corrupt: '${oc.select:gate_by_model.adaptive_fusion.corrupt,{depth_scale: [0.7, 1.4], ray_drop: 0.3, intensity_gain: [0.5, 2.0], range_cut: [0.4, 1.0]}}'
  # x the KL divergence of the gate's weights from (1/2, 1/2): a pull to even weights that the
  # data must outweigh (0: the paper's gate; 0.05 chosen on the development world, docs/models.md)
  gate_prior: ${oc.select:gate_by_model.adaptive_fusion.prior,0.05}
  # out of training, + this x (s_depth - s_reflectance) on the gate's log-odds of reflectance,
  # s a member's typicality (standardised log Mahalanobis distance of its fc1 features to the
  # class means of the scans it trained on; high: unlike them). 0: off, the paper's gate;
  # 1 chosen with the prior on the development world
  gate_typicality: ${oc.select:gate_by_model.adaptive_fusion.typicality,1.0}
  # what the gate reads: pool5 (both members' pool5, the paper's), probs (their
  # log-probabilities: stacking's level-1 input) or probs+typicality (also both typicality
  # scores, the lean learned from the corrupted views; needs gate_typicality 0)
  gate_input: ${oc.select:gate_by_model.adaptive_fusion.input,pool5}
  # out of training, the weights taken to 1/2 + this x (w - 1/2): towards softmax average's
  # even weights, the gate's ranking kept. 1: off, the paper's gate; 0.25 chosen on the
  # development world (docs/models.md)
  gate_shrink: ${oc.select:gate_by_model.adaptive_fusion.shrink,0.25}
data:
  modality: both
