"""The training-free geometric rules: planar front panels + rules -> doors, drawers, flaps, lids.

``funart predict`` / ``funart run`` merge their parts with the decoder's (``funart.model.ensemble``);
``benchmarks/accuracy.py --method geometric`` scores them alone (``funart.baselines`` re-exports
``predict_geometric`` under that name).

Input: one object's O-Voxel (GT-mesh route, object frame; or reconstructed, world frame).
Output: a predicted ``ArticulatedObject`` with the model's conventions (part / FIE ``Grounding``
masks over the O-Voxel rows, mask_domain "ovoxel"; ``Scores.predictor`` = the rule confidence;
joints in the object frame, m / rad; FIE grasp frames by ``funart.geometry.grasp_frame`` with z
the front's normal), so the same converter and evaluator score it.

Steps, all on face maps (grid units, 1 = one cell), one module each:

0. ``frame``: surfaces not known to be meshes (scanned objects reach the rules world-aligned,
   at any yaw, their backs unobserved) are first turned upright-front-facing, and the faces
   looking at an unobserved side dropped; every result is mapped back to the O-Voxel's frame.

1. ``facemap``: for every candidate front (the horizontal axis directions; objects stand upright
   and are axis-aligned in their frame, and reconstructed ones are world-aligned) the object seen
   orthographically as 2D images; ``predict.analyse`` runs steps 2-5 on each and keeps the face
   whose panels' rules score highest (a lid, seen from every face alike, only breaks ties).
2. ``panels``: planar segments of the face (the candidate fronts); on fused surfaces a panel
   holding several handles is cut into one piece per handle (``partition``).
3. ``handles``: handles / knobs (FIEs) inside a panel, protruding or recessed.
4. ``decide``: the rule per panel (door, drawer, flap, sliding pair, or nothing) and per face;
   on fused surfaces, whose panels often span several doors, also the panels' halves, their
   inset door fields (``insets``) and their pieces between two flat depth levels (``steps``)
   as lower-scored alternatives, and a door whose panel carries a horizontal bar handle near
   its top or bottom becomes a flap (``bars``: the fused surface keeps a bar only as a ridge).
5. ``lids``: a boundary line near the top that continues round a side face (refused when a
   panel above it is framed by the strip: a drawer in a table's apron).

Then ``masks`` cuts each part's and handle's cells (higher-scored parts claim cells first),
``joints`` gives each rule's joint with its opening direction resolved (doors and flaps swing
outwards, drawers pull out, lids lift: ``part.extras["range_direction"] = "rule"``), and
``predict.predict_geometric`` assembles the object. Thresholds live in ``config.GeometricConfig``.
"""

from funart.model.rules.config import GeometricConfig
from funart.model.rules.decide import Rule, face_rules, rule_for_panel, sliding_pairs
from funart.model.rules.handles import Handle
from funart.model.rules.joints import rule_joint
from funart.model.rules.lids import find_lid
from funart.model.rules.masks import panel_thickness, rule_cells
from funart.model.rules.panels import Panel, find_panels
from funart.model.rules.predict import analyse, predict_geometric

__all__ = ["GeometricConfig", "Handle", "Panel", "Rule", "analyse", "face_rules", "find_lid", "find_panels",
           "panel_thickness", "predict_geometric", "rule_cells", "rule_for_panel", "rule_joint", "sliding_pairs"]
