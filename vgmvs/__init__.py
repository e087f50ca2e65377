"""vgmvs: high-precision visual servoing with visual geometry models.

``import vgmvs`` is light: no torch, pybullet, opencv or rerun is imported here.
"""

__version__ = "0.1.0"
