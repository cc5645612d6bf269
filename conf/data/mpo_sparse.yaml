# The real Sparse MPO (or any folder laid out like it): set data.root=<dir>.
# Layouts: <root>/<category>/<set>/<scan>.{pcd,ply,bin,npy}, or flat
# <root>/class{c}_set{sss}_scan{nnnnn}.npy (H x W x >=4: x, y, z, reflectance).
defaults:
  - synthetic
  - _self_
source: scans
root: ???
