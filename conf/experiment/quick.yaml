# @package _global_
# The quick profile: the uni-modal table on a 2-core CPU in hours, not the paper's protocol
# (the `quick` preset of 20 scans per set, filters x 0.5, at most 8 epochs: 120 SGD steps); the
# tables' titles say so. Why these settings: narrower or shorter left the CNNs at or below the
# SVM baselines, and 120 steps need an annealed rate (cosine from 1e-2; ResNet-20 5e-2) to
# train (the measurements: CHANGELOG.md).
experiment_name: quick
model_width: 0.5
data:
  preset: quick
  # Train on all nine non-test sets, as the SVM baselines do, for the fixed schedule below:
  # with one set per category held out, validation only picked best.ckpt among 8 (16) epochs
  # (early stopping never fired in 100 runs), and the failures are whole unseen sets. Chosen
  # on a development world (data.sim_seed=1, never tabled): vgg 96.0 -> 96.7, vgg_rwmp
  # 94.5 -> 95.3 on depth, resnet20 88.7 -> 93.8 on reflectance over 10 folds.
  val_split: none
# *_by_model: per-model lookups, left out of the config key (what they pick is in the
# resolved fields), so changing one model's entry re-runs that model only.
epochs_by_model:           # the epoch cap where a model needs another than 8
  resnet20: 16
trainer:
  max_epochs: ${oc.select:epochs_by_model.${model.name},8}
lr_by_model:               # the initial rate where a model needs another than optim.lr's 1e-2
  resnet20: 5.0e-2
optim:
  lr: ${oc.select:lr_by_model.${model.name},1.0e-2}
  schedule: cosine
callbacks:
  rotation:
    step_deg: 3.75         # 96 angles: the figures' rotation curve, written at test (see paper.yaml)
