run:
  dir: ${run_dir}
sweep:
  dir: ${paths.output_root}/${experiment_name}
  subdir: ${model.name}/${data.modality}/fold=${fold}
job:
  chdir: false
help:
  app_name: mpo_lightning.train
  template: |-
    ${hydra.help.header}

    Train and test one fold of a place-categorization model (Nakashima et al. 2018).
    Results: <paths.output_root>/<experiment_name>/<model>/<modality>/fold=<k>/metrics.json

    Examples:
      python -m mpo_lightning.train                                  # fold 0, vgg, depth
      python -m mpo_lightning.train -m fold=0..9 model=vgg_hcc_rwmp  # 10-fold sweep
      python -m mpo_lightning.train model.width=0.25 trainer.max_epochs=2
      python -m mpo_lightning.train data=mpo_sparse data.root=/data/sparse_mpo

    Ranges: `key=a..b` (not Hydra grammar) is rewritten to `key=range(a,b+1)` before Hydra
    parses the command line, so `fold=0..9` sweeps folds 0 to 9 inclusive.

    Keys users override: fold, seed, model, model.width, data, data.modality, data.root,
    data.preset, trainer.max_epochs, paths.output_root, experiment_name, and the
    profiles experiment=tiny|quick|paper.

    == Config groups ==
    $APP_CONFIG_GROUPS

    == Config ==
    $CONFIG

    ${hydra.help.footer}
callbacks:
  sweep_summary:
    _target_: mpo_lightning.runs.status.SweepSummary
