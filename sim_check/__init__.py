"""MuJoCo joint sweeps, plausibility checks, simulation confidence, fusion and plan checks.

Installed as ``funart.sim_check``. MuJoCo is imported lazily inside the functions that use it.

- ``sweep``: ``sweep_joint`` steps one joint through its range (mj_kinematics + mj_collision),
  contacts by partner class, rest contacts subtracted -> ``JointSweep``; ``pairs``: every
  overlapping geom pair of a sweep (``JointSweep.partners``: worst penetration per partner);
- ``cells``: the same sweeps vectorised on O-Voxel cells (mask-only predicted parts: the seam
  model, unobserved space); ``parts``: one part as either engine sees it;
- ``checks``: the plausibility flags (detached, wrong direction, leaves parent, axis far...);
- ``plausibility``: checks on the part's own geometry that no collision shows (exposure normal,
  motion class, inward depth, opening cleared); ``priors``: how parts of each label move;
- ``verdict``: ``check_joint``, one joint's sweep, flags and confidence in either engine;
- ``confidence``: the simulation confidence formula, fusion with the predictor's score;
- ``runner``: ``check_scene`` / ``write_back`` over a scene graph (MuJoCo through funart.export,
  or cells for mask-only objects);
- ``plan``: ``check_motion`` / ``plan_check`` with obstacles, ``swept_volume`` meshes; ``plan_cli``:
  the motion / obstacle text forms the CLI reads;
- ``report``: JSON + Markdown summary + pictures; ``calibration``: corruptions, AUC, fusion fit;
- ``repair``: simulation-backed joint repair: each predicted part's competing joints swept on its
  cells; one replaces the prediction only where the simulation judges it wrong and the alternative
  is verified and fits the handle and seam (``repair_object``).
"""

from funart.sim_check.checks import FLAGS
from funart.sim_check.confidence import ConfidenceConfig, FusionModel, load_fusion, roc_auc, simulation_confidence
from funart.sim_check.model import Obstacle, SimModel
from funart.sim_check.pairs import PairPenetration
from funart.sim_check.plan import MotionCheck, SweptVolume, check_motion, plan_check, swept_volume
from funart.sim_check.runner import CheckConfig, ObjectReport, SceneReport, build_sim, check_joint, check_object, check_scene, write_back
from funart.sim_check.sweep import Contact, JointSweep, MirrorSweep, SweepConfig, sweep_joint

__all__ = [
    "FLAGS",
    "CheckConfig",
    "ConfidenceConfig",
    "Contact",
    "FusionModel",
    "JointSweep",
    "MirrorSweep",
    "MotionCheck",
    "PairPenetration",
    "ObjectReport",
    "Obstacle",
    "SceneReport",
    "SimModel",
    "SweepConfig",
    "SweptVolume",
    "build_sim",
    "check_joint",
    "check_motion",
    "check_object",
    "check_scene",
    "load_fusion",
    "plan_check",
    "roc_auc",
    "simulation_confidence",
    "sweep_joint",
    "swept_volume",
    "write_back",
]
