# Data-parallel training (Lightning DDP). Each process takes data.batch_size scans per step, so
# the effective batch is devices x batch_size; the paper's lr 1e-4 was tuned for 64, so keep
# batch_size x devices = 64 (e.g. data.batch_size=32 on 2 devices) or scale optim.lr with it.
#   python -m mpo_lightning.train trainer=ddp trainer.devices=2 data.batch_size=32
# On CPUs it runs gloo processes: trainer.accelerator=cpu.
defaults:
  - default
  - _self_
strategy: ddp
devices: 2
sync_batchnorm: ${mpo_cuda:}     # batch-norm statistics over all GPUs (SyncBatchNorm is GPU-only)
use_distributed_sampler: false   # the DataModule shards its whole-batch samplers itself
