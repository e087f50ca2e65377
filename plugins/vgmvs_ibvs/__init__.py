"""Feature-based baselines: the point-feature IBVS law, ORB-IBVS and ART-VS (see docs/baselines.md).

cv2 and torch are imported only when an estimator or descriptor backend is built.
"""

from vgmvs_ibvs.artvs import ArtVsEstimator
from vgmvs_ibvs.config import ArtVsConfig, IbvsConfig, OrbIbvsConfig
from vgmvs_ibvs.controller import IbvsController
from vgmvs_ibvs.orb import OrbIbvsEstimator

__all__ = ["ArtVsConfig", "ArtVsEstimator", "IbvsConfig", "IbvsController", "OrbIbvsConfig", "OrbIbvsEstimator"]
