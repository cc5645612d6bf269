# The paper's members of the two member fusions: vgg on depth and vgg_hcc_rwmp on reflectance,
# the fold's best checkpoints under the same output root and experiment. Point one elsewhere
# with model.members.<modality>.ckpt (quote paths that contain '=').
depth:
  model: vgg
  ckpt: ${paths.output_root}/${experiment_name}/vgg/depth/fold=${fold}/checkpoints/best.ckpt
  make: python -m mpo_lightning.train model=vgg data.modality=depth fold=${fold} experiment_name=${experiment_name} paths.output_root=${paths.output_root}
reflectance:
  model: vgg_hcc_rwmp
  ckpt: ${paths.output_root}/${experiment_name}/vgg_hcc_rwmp/reflectance/fold=${fold}/checkpoints/best.ckpt
  make: python -m mpo_lightning.train model=vgg_hcc_rwmp data.modality=reflectance fold=${fold} experiment_name=${experiment_name} paths.output_root=${paths.output_root}
