# os1-128: see hdl32e.yaml for the keys.
defaults:
  - hdl32e
  - _self_
preset: os1-128
