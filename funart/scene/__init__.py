"""The typed description of articulated objects and scenes, and its JSON format on disk."""

from funart.scene.graph import Edge, Node, Room, SceneGraph, single_object_scene
from funart.scene.io import SCHEMA_VERSION, load_scene, save_scene, write_scene
from funart.scene.joint import BASE, JOINT_TYPES, PART_KINDS, Joint
from funart.scene.objects import (
    FIE_LABELS,
    PART_LABELS,
    VOID_PART_LABELS,
    ArticulatedObject,
    FunctionalElement,
    Grounding,
    Part,
    Scores,
    sanitize_name,
)

__all__ = [
    "BASE",
    "FIE_LABELS",
    "JOINT_TYPES",
    "PART_KINDS",
    "PART_LABELS",
    "SCHEMA_VERSION",
    "VOID_PART_LABELS",
    "ArticulatedObject",
    "Edge",
    "FunctionalElement",
    "Grounding",
    "Joint",
    "Node",
    "Part",
    "Room",
    "SceneGraph",
    "Scores",
    "load_scene",
    "sanitize_name",
    "save_scene",
    "single_object_scene",
    "write_scene",
]
