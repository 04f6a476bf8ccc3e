"""A local web viewer for FunArt outputs: parts by kind, FIEs, joint axes, a slider per joint.

three.js (MIT, version pinned in ``static/vendor/VERSION``) is vendored under ``static/vendor``
by ``scripts/vendor_three.sh`` from the npm registry, so nothing is fetched from a CDN at run time.
"""

from funart.viewer.server import ViewerServer, serve

__all__ = ["ViewerServer", "serve"]
