# The embedded synthetic MPO: simulated on first use (progress bar), then reused from the cache.
_target_: mpo_lightning.data.datamodule.MPODataModule
source: synthetic
root: null
preset: small            # tiny (4 scans per set) | quick (20) | small (30) | medium (60) | full (the paper's 34,200)
sim_seed: 0
world: embedded          # embedded | heldout (data/synthetic/heldout.py: never trained on; train refuses it)
cache_dir: ${paths.cache_dir}
modality: depth          # depth | reflectance | both
reflectance: raw        # raw (intensity / full scale) | rank (each scan's own ranks of its returns, in (0, 1): one scale for every sensor)
fold: ${fold}
batch_size: 64           # the paper's
eval_batch_size: 256
val_split: set           # set (one more whole set per category) | random (stratified 10 %: leaks 2 Hz neighbours) | none (fixed schedule, all nine sets)
val_fraction: 0.1
split_seed: ${seed}
flip: true
shift: true
# Sim-to-real domain randomisation of the training batches (on the device, per scan; null: off;
# docs/sim-to-real.md): depth_scale [lo, hi] (the scene's scale), bottom_rows / top_rows k
# (0..k rows return nothing), intensity_gain [lo, hi] (the reflectance channel's gain).
augment:
  depth_scale: null
  bottom_rows: 0
  top_rows: 0
  intensity_gain: null
  range_cut: null        # [lo, hi] of the sensor's maximum range: returns beyond it lost
  sector_mix: null       # m: each training scan takes a sector, U(0, m) of it, from another (CutMix)
  ray_drop: null         # r: each training scan loses a share U(0, r) of its returns, at random pixels
workers: 0               # processes for simulation / ingest; 0 = one per core
on_bad_scan: raise       # raise | skip
category_dirs: {}
sensor: ${sensor}        # the sensor config group (conf/sensor), or a preset name: data.sensor=vlp16
# Sim-to-real domain randomisation of the simulated sensor, per scan (null: the HDL-32E on a car
# roof; its own cache): mount_height [lo, hi] metres, roof_rings [lo, hi] of the lowest rings the
# vehicle hides, sensors [presets] (each scan simulated with one, projected as a real scan of it),
# rotation_hz [lo, hi] (the spin rate: firings per turn), falloff [lo, hi] (the power of the
# intensity's fall-off with range; the default's 1.5), laser_gain sigma (each laser's own gain),
# speckle [lo, hi] (the per-return noise's sigma; the default's 0.4), albedo sigma (each object's
# own reflectivity factor). The four intensity options leave the depth as it is. open_streets share
# (a scene option, per area): that share of the urban areas built with the building line 10-40 m
# back behind big street trees. variety share (a scene option, per area): that share of every
# category's areas built from more layouts (data/synthetic/variety.py: shores with and without
# structures, tracks and clearings, halls and small garages, lots of every kind, lanes and flats,
# squares and arcades). areas_per_set k (a scene option): each set's scans from k areas (scan i
# from area i mod k), each its own layout: k times the layouts for the same scans.
randomize:
  mount_height: null
  roof_rings: null
  sensors: null
  rotation_hz: null
  falloff: null
  laser_gain: null
  speckle: null
  albedo: null
  open_streets: null
  variety: null
  areas_per_set: null
# Unlabelled real scans of the target sensor (files, folders, globs or recordings; null: off):
# each training step adds target_weight x CORAL between their fc1 features and the batch's.
target: null
target_weight: 1.0
on_device: true          # keep the fold on the training device (GPU) and slice batches there
# Rehearsal, for fine-tuning on real data (data=labelled, recordings, mpo_sparse; refused here):
# that share of every training batch drawn from the simulator's scans (data.rehearse: preset,
# sim_seed, randomize, sensor; null: the init_from model's own), so that the head keeps the
# categories the real scans lack. docs/real-data.md.
mix_synthetic: 0.0
rehearse: null
