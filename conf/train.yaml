# Entry config of `python -m mpo_lightning.train`. Every run writes to
#   <paths.output_root>/<experiment_name>/<model>/<modality>/fold=<k>/
defaults:
  - paths: default
  - data: synthetic
  - sensor: hdl32e          # the LiDAR: hdl32e | hdl64e | vlp16 | vlp32c | os1-32 | os1-64 | os1-128
  - model: vgg
  - trainer: default
  - callbacks: default
  - logger: tensorboard
  - hydra: default
  - _self_
  - experiment: null       # a profile: tiny | quick | paper (conf/experiment/)
  - hparams_search: null   # optuna (conf/hparams_search/)

experiment_name: default  # names the output folder: <output_root>/<experiment_name>/<model>/...
model_width: 1.0          # filter scale of every model with a width (experiments set it)
optimized_metric: null    # what a sweeper optimises (returned by the task): a metrics.json key
fold: 0
seed: 0
trust_checkpoint: false   # true: unpickle resume / member checkpoints the unsafe way (only for files you trust)
init_from: null           # a checkpoint of ours whose weights this run starts from (same model, width, channels)
freeze: null              # features: only the fully connected head trains (convolutions and their batch norms kept)
variant: null             # a table row's named variant (conf/table): its runs in <experiment>/<variant>/<model>/...
run_dir: ${paths.output_root}/${experiment_name}/${mpo_subdir:${variant}}${model.name}/${data.modality}/fold=${fold}

# Speed knobs (see docs/performance.md). Grad-CAM always runs in fp32 on the
# uncompiled module.
perf:
  channels_last: auto    # true, false or auto: on unless a conv has < 16 filters (docs/performance.md)
  compile: false         # torch.compile the network

# The paper's recipe (section "Training").
optim:
  lr: 1.0e-4
  momentum: 0.9
  weight_decay: 5.0e-4
  schedule: constant     # constant (the paper's) | cosine (annealed to 0 over max_epochs)
  label_smoothing: 0.0   # training targets (1 - e) one-hot + e / classes (0: off, the paper's)
  average_from: null     # a share s in [0, 1): the model kept is the mean of the weights over the steps after s (null: off)
