# @package _global_
# The recommended simulator-only model for real scans (docs/sim-to-real.md; `make sim2real`):
# the quick profile's recipe (SGD annealed from 1e-2, no validation) at its width (x 0.5) on
# the `small` preset for 12 epochs, with the simulated sensor randomised per scan: its beam
# layout (HDL-32E, HDL-64E, VLP-32C, OS1-64, each projected onto 32 x 384 as a real scan of
# it is: predict's sensor=), its height above the ground (1.0-2.2 m) and how many of its lowest
# rings the vehicle hides (0-3); half the urban areas open streets (the building line 10-40 m
# back behind big street trees; chosen on the four labelled real scans of
# ../shared/real_places.csv, so its score there is optimistic); and every training scan's scene
# scaled by s, log-uniform in [0.8, 1.25] (a street's width or a clearing's size alone cannot
# name the place; chosen on the held-out world, data/synthetic/heldout.py, never trained on:
# +4.7 points over three seeds, the shared scans as before); since 2026-12-25, each set's 30
# scans spread over six areas of its category's own builder (more layouts for the same scans)
# and a random share of every training scan's returns dropped, as real sensors lose them
# (chosen on the held-out world: +11.8 and +12.4 points over three seeds on two machines, the
# shared scans 20 of 24 right over those six seeds, as the profile before). Depth only.
defaults:
  - quick
  - _self_
experiment_name: sim2real
model_width: 0.5
trainer:
  max_epochs: 12
data:
  preset: small
  augment:
    depth_scale: [0.8, 1.25]
    ray_drop: 0.15
  randomize:
    sensors: [hdl32e, hdl64e, vlp32c, os1-64]
    mount_height: [1.0, 2.2]
    roof_rings: [0, 3]
    open_streets: 0.5
    areas_per_set: 6
callbacks:
  rotation:
    step_deg: 30           # the figures' 96 angles are the tables' profiles' (quick, paper)
