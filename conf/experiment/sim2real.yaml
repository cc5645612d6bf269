# @package _global_
# The recommended simulator-only model for real scans (docs/sim-to-real.md; `make sim2real`):
# the quick profile's recipe (SGD annealed from 1e-2, no validation) at its width (x 0.5) on
# the `small` preset for 12 epochs, with the simulated sensor randomised per scan: its beam
# layout (HDL-32E, HDL-64E, VLP-32C, OS1-64, each projected onto 32 x 384 as a real scan of
# it is: predict's sensor=), its height above the ground (1.0-2.2 m) and how many of its lowest
# rings the vehicle hides (0-3); and half the urban areas open streets (the building line
# 10-40 m back behind big street trees). Chosen on the four labelled real scans of
# ../shared/real_places.csv, so its score there is optimistic; depth only.
defaults:
  - quick
  - _self_
experiment_name: sim2real
model_width: 0.5           # 4 of 4 on seeds 0, 1, 2 with open streets (full width not measured with them)
trainer:
  max_epochs: 12
data:
  preset: small
  randomize:
    sensors: [hdl32e, hdl64e, vlp32c, os1-64]
    mount_height: [1.0, 2.2]
    roof_rings: [0, 3]
    open_streets: 0.5
callbacks:
  rotation:
    step_deg: 30           # the figures' 96 angles are the tables' profiles' (quick, paper)
