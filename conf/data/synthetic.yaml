# The embedded synthetic MPO: simulated on first use (progress bar), then reused from the cache.
_target_: mpo_lightning.data.datamodule.MPODataModule
source: synthetic
root: null
preset: small            # tiny (4 scans per set) | quick (20) | small (30) | full (the paper's 34,200)
sim_seed: 0
cache_dir: ${paths.cache_dir}
modality: depth          # depth | reflectance | both
fold: ${fold}
batch_size: 64           # the paper's
eval_batch_size: 256
val_split: set           # set (one more whole set per category) | random (stratified 10 %: leaks 2 Hz neighbours) | none (fixed schedule, all nine sets)
val_fraction: 0.1
split_seed: ${seed}
flip: true
shift: true
workers: 0               # processes for simulation / ingest; 0 = one per core
on_bad_scan: raise       # raise | skip
category_dirs: {}
sensor: ${sensor}        # the sensor config group (conf/sensor), or a preset name: data.sensor=vlp16
on_device: true          # keep the fold on the training device (GPU) and slice batches there
