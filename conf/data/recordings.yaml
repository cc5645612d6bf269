# A robot's own drives, labelled by time span: set data.labels=<csv> of
# recording,start_s,end_s,category[,set] (paths relative to the CSV; or start_stamp,end_stamp
# for the rotations' own time stamps). Every every_n-th rotation inside a span is a scan of its
# category; a span is a set (default <recording>#<k>), and fold k tests on set k of every
# category that has one. docs/real-data.md, "Your own robot's places".
defaults:
  - mpo_sparse
  - _self_
source: recordings
root: null
labels: ???
val_split: none          # a few spans: no whole set to spare for validation (random leaks neighbours)
