# A handful of labelled real scans: data.labels=<csv> of file,category[,sensor][,set], the CSV
# that `predict labels=` scores (paths relative to the CSV). Each scan is read as predict reads
# it (its row's sensor preset, else data.sensor). Sets: the set column (fold k tests set k), or
# each scan its own set, so that fold k tests the CSV's k-th scan (leave-one-out).
# docs/real-data.md, "A few labelled scans".
defaults:
  - mpo_sparse
  - _self_
source: labelled
root: null
labels: ???
val_split: none          # a few scans: none to spare for validation
