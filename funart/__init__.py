"""FunArt: articulation-aware functional 3D scene graphs, exported and verified in simulation.

Heavy dependencies (torch, mujoco, open3d, pxr) are imported only by the modules that need
them, so ``import funart`` and ``funart --help`` stay fast.
"""

from funart.errors import (
    ConfigError,
    ExportError,
    FunArtError,
    InputError,
    ModelError,
    SceneFormatError,
    SimCheckError,
)

__version__ = "0.1.0"

__all__ = [
    "ConfigError",
    "ExportError",
    "FunArtError",
    "InputError",
    "ModelError",
    "SceneFormatError",
    "SimCheckError",
    "__version__",
]
