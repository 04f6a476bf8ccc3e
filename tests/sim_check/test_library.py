"""Ground-truth joints of procedural and PartNet-Mobility objects sweep with high confidence,
their corruptions with low confidence (slow: CoACD; set FUNART_SLOW=1)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from funart.export.collision import CollisionConfig, decompose_scene
from funart.scene import SceneGraph
from funart.sim_check.calibration import joint_cases
from funart.sim_check.confidence import roc_auc
from funart.sim_check.runner import CheckConfig, check_scene

REPO = Path(__file__).resolve().parents[2]
CACHE = Path(os.environ.get("FUNART_COACD_CACHE", REPO / ".cache" / "coacd"))


@pytest.mark.slow
@pytest.mark.parametrize("category", ["base_cabinet", "drawer_chest", "microwave", "fridge", "toilet"])
def test_procgen_ground_truth_high_corruptions_low(category):
    from funart.procgen import CATEGORIES, generate_object

    if category not in CATEGORIES:
        pytest.skip(f"procgen has no category {category}")
    obj = generate_object(category, 0, name=f"{category}_0")
    coll = decompose_scene(SceneGraph(obj.name, [obj]), CollisionConfig(), cache_dir=CACHE, progress=False)
    cases = joint_cases(obj, coll, CheckConfig(include_room=False))
    gt = [c for c in cases if c.label == 1]
    # buttons travel a few mm, below what the hulls resolve: neutral 0.5 by design
    assert gt and all(c.confidence > 0.8 or "small_motion" in c.flags for c in gt), [(c.part, c.confidence, c.flags) for c in gt]
    assert all(c.confidence == 0.5 for c in gt if "small_motion" in c.flags)
    # buttons (a few mm of travel) are neutral by design: judge the other parts
    labels = {p.name: p.label for p in obj.parts}
    rest = [c for c in cases if labels[c.part] != "button"]
    bad = [c.confidence for c in rest if c.label == 0]
    assert bad and np.median(bad) < 0.2
    assert roc_auc([c.confidence for c in rest], [c.label for c in rest]) > 0.9


@pytest.mark.slow
@pytest.mark.shared
@pytest.mark.parametrize("object_id", ["100189", "46408", "45963", "7119"])
def test_partnet_ground_truth_sweeps_clean(partnet_dir, object_id):
    from funart.datasets.partnet_mobility import load_partnet_mobility

    obj = load_partnet_mobility(partnet_dir / object_id, name=f"pm_{object_id}")
    scene = SceneGraph(obj.name, [obj])
    coll = decompose_scene(scene, CollisionConfig(), cache_dir=CACHE, progress=False)
    rep = check_scene(scene, coll, CheckConfig(include_room=False))
    assert rep.joints and all(js.confidence > 0.6 for js in rep.joints), [(j.part, j.confidence, j.flags) for j in rep.joints]
