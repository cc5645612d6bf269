# @package _global_
# Adaptive fusion: a gate on the members' pool5 weights their probabilities; only the gate trains.
# Members (the paper's choice): vgg on depth, vgg_hcc_rwmp on reflectance, found under the
# same output root and experiment; override model.members.<modality>.ckpt to point elsewhere.
model:
  name: adaptive_fusion
  members:
    depth:
      model: vgg
      ckpt: ${paths.output_root}/${experiment}/vgg/depth/fold=${fold}/checkpoints/best.ckpt
      make: python -m mpo_lightning.train model=vgg data.modality=depth fold=${fold} experiment=${experiment} paths.output_root=${paths.output_root}
    reflectance:
      model: vgg_hcc_rwmp
      ckpt: ${paths.output_root}/${experiment}/vgg_hcc_rwmp/reflectance/fold=${fold}/checkpoints/best.ckpt
      make: python -m mpo_lightning.train model=vgg_hcc_rwmp data.modality=reflectance fold=${fold} experiment=${experiment} paths.output_root=${paths.output_root}
data:
  modality: both
