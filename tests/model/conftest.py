"""Shared small inputs for the model tests (tiny preset, synthetic tokens)."""

from __future__ import annotations

import pytest
import torch

from funart.model.config import get_preset


@pytest.fixture(autouse=True)
def _single_thread():
    # The test machine's 2 cores are shared; one intra-op thread avoids oversubscription.
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.fixture
def tiny_cfg():
    return get_preset("tiny")
