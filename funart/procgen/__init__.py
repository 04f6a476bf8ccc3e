"""Procedural articulated assets and scenes with exact ground truth.

``generate_object(category, seed)`` builds one articulated object (hollow carcasses, inset or
overlay fronts with real gaps, drawers in cavities, handles whose faces are the FIE regions);
``generate_scene(seed)`` places several of them in a room and computes each part's
collision-free range. Every mesh is one watertight manifold built with manifold3d booleans.
"""

from funart.procgen.composer import ComposerConfig, compute_free_ranges, generate_scene
from funart.procgen.generate import CATEGORIES, generate_object

__all__ = ["CATEGORIES", "ComposerConfig", "compute_free_ranges", "generate_object", "generate_scene"]
