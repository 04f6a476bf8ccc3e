"""The items of a benchmark split: objects (GT-object setting) and scenes (reconstructed setting)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from funart.config_checks import require_integers
from funart.errors import ConfigError
from funart.eval.pm_rooms import Placement

ObjectSource = Literal["procgen", "partnet-mobility"]
SceneSource = Literal["procgen-scene", "pm-room", "articulate3d"]
Setting = Literal["gt-objects", "reconstructed"]
SETTINGS: tuple[str, ...] = ("gt-objects", "reconstructed")


# ------------------------------------------------------------------------------------------------
# items
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ObjectItem:
    """One object of the GT-object setting. ``id`` is also the object's name."""

    id: str
    source: ObjectSource
    category: str
    seed: int | None = None
    """procgen: the ``generate_object`` seed."""
    pm_id: str | None = None
    """partnet-mobility: the object id (a row of INDEX.tsv)."""


@dataclass(frozen=True)
class CaptureSpec:
    """The virtual capture of a scene (``funart.capture.CaptureConfig``; seed = the item's)."""

    frames: int = 40
    width: int = 320
    height: int = 240

    def __post_init__(self) -> None:
        require_integers(self, 1, "frames", "width", "height")


@dataclass(frozen=True)
class SceneItem:
    """One scene of the end-to-end (reconstructed) setting.

    procgen-scene: ``generate_scene(seed, n_objects)``; pm-room: the PartNet-Mobility objects of
    ``placements`` in one room (``funart.eval.pm_rooms``; a ``pm_id`` without placements: that
    object centred against the north wall); both are captured with ``capture`` (seed = ``seed``).
    articulate3d: ``path`` is the scan's annotation folder (``read_articulate3d_scene``); the
    method needs a posed RGB-D sequence of the scan in the funart-rgbd layout at ``path/rgbd``
    (e.g. converted from the ScanNet++ iPhone stream, in the scan's frame): see
    ``articulate3d_sequence``.
    """

    id: str
    source: SceneSource
    seed: int = 0
    n_objects: int | None = None
    pm_id: str | None = None
    path: str | None = None
    capture: CaptureSpec = field(default_factory=CaptureSpec)
    placements: tuple[Placement, ...] = ()

    @property
    def pm_placements(self) -> tuple[Placement, ...]:
        """pm-room: the placements (a lone ``pm_id``: centred against the north wall)."""
        return self.placements or ((Placement(str(self.pm_id)),) if self.pm_id else ())


@dataclass(frozen=True)
class SeedRange:
    """Half-open seed range [start, stop) of a training split."""

    start: int
    stop: int

    def __post_init__(self) -> None:
        if not 0 <= self.start < self.stop:
            raise ConfigError(f"SeedRange: expected 0 <= start < stop, got [{self.start}, {self.stop})")

    def __contains__(self, seed: int) -> bool:
        return self.start <= seed < self.stop


__all__ = ["SETTINGS", "CaptureSpec", "ObjectItem", "SceneItem", "SeedRange", "Setting"]
