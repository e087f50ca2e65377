"""Scale-normalised pre-training of a small VGGT-Ω on procedurally randomised PyBullet tabletops (not the task scenes)."""
