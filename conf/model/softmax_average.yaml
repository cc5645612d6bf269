# @package _global_
# Softmax average of two trained uni-modal models of this fold (nothing is trained).
# Members (the paper's choice): vgg on depth, vgg_hcc_rwmp on reflectance, found under the
# same output root and experiment; override model.members.<modality>.ckpt to point elsewhere.
model:
  name: softmax_average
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
