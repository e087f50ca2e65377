from vgmvs.hookspecs import hookimpl
from vgmvs_reference import (
    KinematicRobot,
    KinematicRobotConfig,
    KinematicScene,
    KinematicSceneConfig,
    OracleConfig,
    OracleEstimator,
)


@hookimpl
def vgmvs_register(registry) -> None:
    registry.add_robot("kinematic", KinematicRobot, KinematicRobotConfig)
    registry.add_scene("kinematic_scene", KinematicScene, KinematicSceneConfig)
    registry.add_estimator("oracle", OracleEstimator, OracleConfig)
