_target_: lightning.pytorch.Trainer
max_epochs: 20           # the paper stops early (patience 10); this bounds a CPU run
accelerator: auto
devices: 1
precision: ${mpo_precision:}   # bf16-mixed where the CPU/GPU does bf16 fast, else 32-true
log_every_n_steps: 10
num_sanity_val_steps: 0
benchmark: true          # cudnn.benchmark on GPUs (fixed 32 x 384 inputs); no effect on CPUs
deterministic: ${mpo_deterministic:}  # 'warn' on CPUs (cheap), off on GPUs
default_root_dir: ${run_dir}
