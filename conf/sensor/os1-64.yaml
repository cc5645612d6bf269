# os1-64: see hdl32e.yaml for the keys.
defaults:
  - hdl32e
  - _self_
preset: os1-64
