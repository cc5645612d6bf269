# The real Sparse MPO (or any folder laid out like it): set data.root=<dir>.
# Layouts: <root>/<category>/<set>/<scan>.{pcd,ply,bin,npy}, or flat
# <root>/class{c}_set{sss}_scan{nnnnn}.npy (H x W x >=4: x, y, z, reflectance).
defaults:
  - synthetic
  - _self_
# A set may also be one recording (a ROS bag, a Velodyne pcap: one drive), read as every
# every_n-th rotation: <root>/<category>/<drive>.{bag,pcap,mcap,db3} or a ROS 2 bag folder.
source: scans
root: ???
intensity_scale: auto   # full scale of the files' intensity where the format does not fix it (1, 255, 65535); auto: from the data, logged
every_n: 1              # of a recording's rotations, keep every n-th (the Sparse MPO kept 2 Hz of 10 Hz: 5)
topic: null             # a bag's PointCloud2 topic; null: the bag's only one
