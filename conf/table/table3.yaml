# The paper's multi-modal comparison (its Table 3). One specification for the driver
# (`reproduce table3`: the sweeps, in dependency order) and the report (the rows, beside the
# paper's numbers in resources/paper_results.csv).
title: Multi-modal place categorization
sweeps:  # each: Hydra overrides of one multirun; the member fusions need the first two
  - ["model=vgg", "data.modality=depth"]
  - ["model=vgg_hcc_rwmp", "data.modality=reflectance"]
  - ["model=early_fusion,late_fusion"]
  - ["model=softmax_average,adaptive_fusion"]
  # the paper's gate (the training scans once and as they are, no prior, no typicality lean,
  # no shrink) beside the default one, in its own folder
  - ["model=adaptive_fusion", "variant=paper_gate", "model.gate_views=1", "model.gate_corrupt=null",
     "model.gate_prior=0", "model.gate_typicality=0", "model.gate_shrink=1.0"]
rows:  # paper_table, input, approach (= our model), our modality[, variant]
  - [multimodal, depth, vgg, depth]
  - [multimodal, reflectance, vgg_hcc_rwmp, reflectance]
  - [multimodal, depth+reflectance, softmax_average, both]
  - [multimodal, depth+reflectance, adaptive_fusion, both]
  - [multimodal, depth+reflectance, adaptive_fusion, both, paper_gate]
  - [multimodal, depth+reflectance, early_fusion, both]
  - [multimodal, depth+reflectance, late_fusion, both]
baselines: false
