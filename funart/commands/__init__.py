"""CLI subcommands, one module per command group.

Every module here is imported when the parser is built and registers its subcommands with
``funart.cli.command``. Modules must not import heavy libraries (torch, mujoco, open3d, pxr)
at module level: do it inside the run function, so ``funart --help`` stays fast.
"""

import importlib
import pkgutil

for _info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
    importlib.import_module(f"{__name__}.{_info.name}")
