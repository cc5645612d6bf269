# The paper's baseline (table "Baseline Architecture"). Keys other than `name` go to
# mpo_lightning.models.create(name, in_channels, num_classes, **kwargs).
name: vgg
width: ${model_width}   # scales every conv's filters (experiment=quick sets 0.5)
