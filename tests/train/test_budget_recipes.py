"""The same-budget backbone comparison recipes (bb_v1 / bb_v2) differ only in what they compare."""

from __future__ import annotations

import dataclasses

from funart.train.recipe import load_recipe


def test_bb_recipes_differ_only_in_backbone_work_and_f0_width():
    v1, v2 = load_recipe("bb_v1"), load_recipe("bb_v2")
    assert (v1.backbone, v2.backbone) == ("native", "native-v2")
    assert v1.work != v2.work
    assert [dataclasses.asdict(s) for s in v1.sources] == [dataclasses.asdict(s) for s in v2.sources]
    assert (v1.resolution, v1.seed, v1.preset, v1.label_distance_voxels) == (v2.resolution, v2.seed, v2.preset, v2.label_distance_voxels)
    (s1,), (s2,) = v1.stages, v2.stages
    assert s1.train == s2.train and s1.loss == s2.loss and s1.repeat_pm == s2.repeat_pm and s1.init_from is s2.init_from is None
    assert s2.model == {**s1.model, "f0_dim": 64}
