# ResNet-20 of He et al.'s CIFAR-10 experiment (the paper's ResNet baseline).
name: resnet20
width: 1.0
hcc: false               # true: horizontal circular convolutions
