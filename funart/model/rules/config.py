"""Settings of the geometric rules: thresholds in m and rad (``*_vox`` in O-Voxel cells) and the
score each rule gives its parts."""

from __future__ import annotations

from dataclasses import dataclass

from funart.errors import ConfigError, listed
from funart.model.rules.facemap import FACES


@dataclass(frozen=True)
class GeometricConfig:
    """Rules and thresholds (m, rad; ``*_vox`` in O-Voxel cells)."""

    faces: tuple[str, ...] = ("-y", "+y", "-x", "+x")
    """candidate fronts (ties go to the first)."""
    band_vox: float = 1.0
    step_vox: float = 0.6
    surface: str = "auto"
    """"mesh" (O-Voxel of a mesh: flags mark real edges), "fused" (TSDF route: flags are noise)
    or "auto" (``is_noisy``: by the share of columns with in-plane flags)."""
    max_inplane_frac: float = 0.45
    """auto: faces with in-plane flags on more columns than this are fused surfaces (set between
    what the mesh fronts of the procedural categories and fused TSDF surfaces reach)."""
    noisy_step_vox: float = 0.8
    noisy_protrude_vox: float = 1.0
    noisy_keep_protrusion_vox: float | None = 0.9
    """fused surfaces: columns standing this far in front of the surface around them keep their
    depth (handles; None: filter everything). Just under one cell: a knob one cell proud stands
    1.0 give or take the fused surface's hundredths, so a 1.0 level loses half of them."""
    noisy_keep_window: int = 5
    """fused surfaces: the median over this many columns a side is the surface a protrusion is
    measured against (a knob up to about half as many columns across does not lift it)."""
    recessed_handles: bool = True
    """flat holes inside a panel count as recessed grips (off on fused surfaces: noise)."""
    min_handle_cells: int = 1
    fused_partition: bool = True
    """fused surfaces: cut panels holding several handles into one piece per handle
    (``funart.model.rules.partition``)."""
    fused_insets: bool = True
    """fused surfaces: cut handle-less panels holding two or more inset door fields into one
    piece per field (``funart.model.rules.insets``)."""
    inset_depth_vox: float = 0.2
    """an inset field lies this far behind its panel's frame level (grid units)."""
    inset_min_m: float = 0.12
    """an inset field is at least this wide and tall (narrower low strips are rails, grooves)."""
    inset_frame_m: float = 0.05
    """how far a door reaches beyond its inset field's box (the frame's width)."""
    fused_bars: bool = True
    """fused surfaces: a door whose panel carries a horizontal bar near its top or bottom (and
    no vertical one near a side) is a flap hinged at the other edge (``funart.model.rules.bars``)."""
    bar_vox: float = 0.3
    """a bar's rows stand this far in front of its panel's level (grid units)."""
    bar_frac: float = 0.6
    """a bar spans at least this share of its panel's width (height)."""
    fused_steps: bool = True
    """fused surfaces: also offer each panel's pieces between two flat depth levels (a door
    standing proud of its neighbour, ``funart.model.rules.steps``) as doors."""
    level_step_vox: float = 0.25
    """two levels of a panel differ by more than this (grid units)."""
    level_flat_vox: float = 0.3
    """a level's column (row) medians stay within this over a door's width (height)."""
    fused_splits: bool = True
    """fused surfaces: also offer each panel's halves as doors (``decide.split_alternatives``)."""
    scan_frame: bool = True
    """surfaces not known to be meshes: rotate the cells upright-front-facing and drop the faces
    that look at an unobserved side (``funart.model.rules.frame``) before the face maps."""
    yaw_step_deg: float = 0.5
    front_band_vox: float = 3.0
    front_margin: float = 0.15
    lids: bool = True
    """look for lids (off on fused surfaces, whose boundary rows are noise)."""
    min_panel_m: float = 0.08
    min_fill: float = 0.6
    open_panels: bool = False
    """components filling under ``min_fill`` of their box are opened by a ``min_panel_m``
    square and their parts tried again (``find_panels``; on for fused surfaces)."""
    fused_open_panels: bool = True
    """``open_panels`` on fused surfaces (``face_rules`` sets it with the other fused settings)."""
    protrude_vox: float = 0.45
    max_handle_long_m: float = 0.9
    max_handle_short_m: float = 0.12
    panel_band_m: float = 0.035
    max_protrude_m: float = 0.08
    edge_frac: float = 0.3
    min_door_m: float = 0.15
    """narrower panels (control strips, stiles) are not doors."""
    lid_max_strip_m: float = 0.15
    lid_min_width_frac: float = 0.8
    """a panel above a lid's line narrower than this share of the front's width is a drawer or
    door front framed by the strip (a table's apron), so the strip is not a lid."""
    max_panel_thickness_m: float = 0.1
    """appliance doors (fridges, dishwashers) are thick: their back face is searched this deep."""
    min_door_height_m: float = 0.2
    """a lid's front strip (above its line) is at most this tall."""
    drawer_aspect: float = 1.6
    flap_max_height_ratio: float | None = None
    """a flap's panel is at most this many times taller than wide (None: no limit)."""
    noisy_flap_max_height_ratio: float | None = 1.3
    """fused surfaces (where the handle's height on a panel is uncertain): a tall panel with a
    handle near its top or bottom is a door, not a flap (room doors; oven and dishwasher doors
    are not much taller than wide)."""
    door_span_rad: float = 1.75
    flap_span_rad: float = 1.5
    lid_span_rad: float = 1.5
    drawer_travel_frac: float = 0.7
    lid_line_frac: float = 0.7
    lid_side_frac: float = 0.6
    lid_top_frac: float = 0.3
    scores: tuple[tuple[str, float], ...] = (
        ("door", 0.85), ("drawer", 0.8), ("flap", 0.6), ("sliding", 0.6), ("lid", 0.55),
        ("door_nohandle", 0.3), ("drawer_nohandle", 0.3), ("inset", 0.45), ("handle", 0.8), ("recess", 0.6), ("split", 0.25),
    )

    def __post_init__(self) -> None:
        bad = [f for f in self.faces if f not in FACES or f == "+z"]
        if bad or not self.faces:
            raise ConfigError(f"GeometricConfig.faces: {listed(self.faces)}, expected a non-empty subset of {listed([f for f in FACES if f != '+z'])}")
        for name in ("min_panel_m", "panel_band_m", "max_handle_long_m", "max_handle_short_m", "step_vox", "band_vox"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"GeometricConfig.{name}: expected > 0, got {getattr(self, name)!r}")
        if self.surface not in ("auto", "mesh", "fused"):
            raise ConfigError(f"GeometricConfig.surface: {self.surface!r}, expected auto, mesh or fused")

    def score(self, rule: str) -> float:
        return dict(self.scores)[rule]


__all__ = ["GeometricConfig"]
