# @package _global_
# Late fusion: one conv stream per modality up to pool5, shared fc1 / fc2.
model:
  name: late_fusion
  base: vgg              # any VGG variant: vgg | vgg_hcc | vgg_rwmp | vgg_hcc_rwmp
  width: ${model_width}  # experiments scale it (model_width)
data:
  modality: both
