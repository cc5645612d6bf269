model_checkpoint:         # best.ckpt: the lowest validation loss (what test uses)
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${run_dir}/checkpoints
  filename: best
  monitor: val/loss
  mode: min
  save_top_k: 1
  save_last: false
  auto_insert_metric_name: false
# last.ckpt every epoch, to resume from (Lightning's save_last only writes it when best.ckpt
# improves); the previous one is kept as last-previous.ckpt.
latest_checkpoint:
  _target_: lightning.pytorch.callbacks.ModelCheckpoint
  dirpath: ${run_dir}/checkpoints
  filename: last
  monitor: null
  save_top_k: 1
  every_n_epochs: 1
  enable_version_counter: false
  auto_insert_metric_name: false
early_stopping:
  _target_: lightning.pytorch.callbacks.EarlyStopping
  monitor: val/loss
  mode: min
  patience: 10
# Grad-CAM (Captum LayerGradCam) at the end of test: examples, per-category averages, rotations.
gradcam:
  _target_: mpo_lightning.callbacks.GradCAM
  layer: pool5
  examples: 2
  every_n_val_epochs: 0    # > 0: also every N validation epochs (on a few val batches)
  rotations: true
# Test accuracy against the horizontal rotation of the input (rotation.csv + plot).
rotation:
  _target_: mpo_lightning.callbacks.RotationRobustness
  step_deg: 30
