"""Feature-based baselines: the point-feature IBVS law, ORB-IBVS and ART-VS."""
