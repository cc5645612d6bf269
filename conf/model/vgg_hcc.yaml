defaults:
  - vgg
  - _self_
name: vgg_hcc
