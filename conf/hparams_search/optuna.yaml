# @package _global_
# Optuna (hydra-optuna-sweeper) over lr, weight decay and width, on one fold, minimising the
# best validation loss (never the test accuracy: that would tune on the test set).
#   python -m mpo_lightning.train -m hparams_search=optuna fold=0 hydra.sweeper.n_trials=20
defaults:
  - override /hydra/sweeper: optuna

optimized_metric: best_val_loss
experiment_name: hparams_search
# each trial its own run (its own checkpoints: a trial never resumes another's)
run_dir: ${paths.output_root}/${experiment_name}/${model.name}/${data.modality}/fold=${fold}/trial=${hydra:job.num}

hydra:
  mode: MULTIRUN
  sweep:
    subdir: ${model.name}/${data.modality}/fold=${fold}/trial=${hydra:job.num}
  sweeper:
    _target_: hydra_plugins.hydra_optuna_sweeper.optuna_sweeper.OptunaSweeper
    storage: null
    study_name: mpo_${model.name}_${data.modality}
    n_jobs: 1
    direction: minimize
    n_trials: 20
    sampler:
      _target_: optuna.samplers.TPESampler
      seed: 1234
      n_startup_trials: 5
    params:
      optim.lr: tag(log, interval(1e-5, 1e-2))
      optim.weight_decay: tag(log, interval(1e-6, 1e-2))
      model.width: choice(0.125, 0.25, 0.5, 1.0)
