# hdl64e: see hdl32e.yaml for the keys.
defaults:
  - hdl32e
  - _self_
preset: hdl64e
