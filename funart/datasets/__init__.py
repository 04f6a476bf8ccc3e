"""Readers that turn published datasets into FunArt scene-model objects.

One module per dataset (``funart.datasets.partnet_mobility``, ...). Keep this file free of
imports: callers import the reader they need, so importing the package costs nothing.
"""
