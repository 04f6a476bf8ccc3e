"""Training the part predictor: dataset interface, example building, loop, checkpoints, curves.

Modules: ``data`` (TrainingExample, preparation, collation), ``build`` (examples from GT objects
through O-Voxel + backbone), ``synthetic`` (planted examples for tests / smoke runs), ``store``
(examples on disk), ``config`` (TrainConfig), ``schedule``, ``checkpoint`` (resumable),
``curves``, ``metrics``, ``loop`` (Trainer). ``python -m funart.train --help`` runs a training.
Importing this package does not import torch.
"""
