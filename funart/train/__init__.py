"""Training the part predictor (``funart train``): recipes, data, stages, evaluation, shipping.

Modules: ``recipe`` (TOML recipes with explicit splits; ``recipes/``), ``sources`` (pluggable
data sources: procedural, PartNet-Mobility, reconstructed, synthetic), ``prepare`` (O-Voxels,
labels, features, token selections), ``recon`` (reconstructed examples through ``funart run``'s
stages), ``fit`` (one resumable stage), ``evaluate`` (validation splits, token coverage),
``ship`` (fp16 export, training record), ``fusion`` (the predictor / simulation score fusion
fit); the trainer itself: ``data`` (TrainingExample, preparation, collation), ``build``,
``synthetic``, ``store``, ``config`` (TrainConfig), ``schedule``, ``checkpoint``, ``curves``,
``metrics``, ``loop`` (Trainer), ``augment``. Importing this package does not import torch.
"""
