"""Reference plugin: a kinematic free-flying camera robot, an oracle estimator and a kinematic scene.

Pure numpy, no simulator: the loop's behaviour (convergence, clamps, timeouts, failures) is tested with it,
and it is the worked example of CONTRIBUTING.md.
"""

from vgmvs_reference.kinematic_robot import KinematicRobot, KinematicRobotConfig
from vgmvs_reference.kinematic_scene import KinematicScene, KinematicSceneConfig
from vgmvs_reference.oracle import OracleConfig, OracleEstimator

__all__ = ["KinematicRobot", "KinematicRobotConfig", "KinematicScene", "KinematicSceneConfig",
           "OracleEstimator", "OracleConfig"]
