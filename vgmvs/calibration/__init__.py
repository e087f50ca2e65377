"""Hand–eye calibration with a ChArUco board (``vgmvs calibrate hand-eye``): board, pose planning, solver.

Robot-agnostic like ``vgmvs collect``: it drives any ``Robot`` through its interface (``reset``, ``capture``,
``ee_pose``). OpenCV is imported inside the functions that need it, not at ``import vgmvs``.
"""
