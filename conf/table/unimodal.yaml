# The paper's uni-modal comparison: four VGG variants and ResNet-20 on each modality, and the
# hand-engineered baselines (LBP, GIST, Spin-Image into RBF-SVMs).
title: Uni-modal place categorization
sweeps:
  - ["model=vgg,vgg_rwmp,vgg_hcc,vgg_hcc_rwmp,resnet20", "data.modality=depth,reflectance"]
rows:
  - [unimodal, depth, spin_image_rbf_svm, depth]
  - [unimodal, depth, gist_rbf_svm, depth]
  - [unimodal, depth, lbp_rbf_svm, depth]
  - [unimodal, depth, resnet20, depth]
  - [unimodal, depth, vgg, depth]
  - [unimodal, depth, vgg_rwmp, depth]
  - [unimodal, depth, vgg_hcc, depth]
  - [unimodal, depth, vgg_hcc_rwmp, depth]
  - [unimodal, reflectance, gist_rbf_svm, reflectance]
  - [unimodal, reflectance, lbp_rbf_svm, reflectance]
  - [unimodal, reflectance, resnet20, reflectance]
  - [unimodal, reflectance, vgg, reflectance]
  - [unimodal, reflectance, vgg_rwmp, reflectance]
  - [unimodal, reflectance, vgg_hcc, reflectance]
  - [unimodal, reflectance, vgg_hcc_rwmp, reflectance]
baselines: true
