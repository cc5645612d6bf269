defaults:
  - vgg
  - _self_
name: vgg_rwmp
# each row of pool5 pooled to its maximum (the paper's); max+mean: its mean beside it
row_pool: max
