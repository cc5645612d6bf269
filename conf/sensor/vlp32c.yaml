# vlp32c: see hdl32e.yaml for the keys.
defaults:
  - hdl32e
  - _self_
preset: vlp32c
