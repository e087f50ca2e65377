"""Real hardware: the ``realsense`` camera, the ``franka`` and ``ur`` arms (docs/real_robot.md).

Each needs an optional extra (``pip install "vgmvs[realsense]"``, ``vgmvs[franka]``, ``vgmvs[ur]``); the SDKs are
imported only when a component is built, so ``vgmvs plugins`` and config validation work without them.
"""
