# @package _global_
# Early fusion: the uni-modal network on the 2-channel stack (depth, reflectance).
model:
  name: early_fusion
  base: vgg              # any VGG variant: vgg | vgg_hcc | vgg_rwmp | vgg_hcc_rwmp
  width: ${model_width}  # experiments scale it (model_width)
data:
  modality: both
