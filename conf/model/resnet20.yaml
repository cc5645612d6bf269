# ResNet-20 of He et al.'s CIFAR-10 experiment (the paper's ResNet baseline).
name: resnet20
width: ${model_width}  # experiments scale it (model_width)
hcc: false               # true: horizontal circular convolutions
