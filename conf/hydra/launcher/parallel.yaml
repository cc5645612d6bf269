# @package hydra.launcher
# Parallel jobs on one machine (joblib processes: nothing CUDA is pickled, each job opens its
# own device). loky gives each job its share of the cores (OMP_NUM_THREADS = cores // n_jobs):
#   python -m mpo_lightning.train -m hydra/launcher=parallel hydra.launcher.n_jobs=2 fold=0..9
defaults:
  - joblib
n_jobs: 2
backend: loky
