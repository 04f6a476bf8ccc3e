"""Export of functional scene graphs: CoACD collision hulls, URDF / MJCF / OpenUSD, validation.

Installed as ``funart.export``. Heavy libraries (coacd, mujoco, pxr) are imported inside the
functions that need them, so importing this package is cheap.
"""
