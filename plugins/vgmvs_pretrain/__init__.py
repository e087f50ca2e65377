"""Scale-normalised pre-training of a small VGGT-Ω on randomised PyBullet tabletops (not the task scenes)."""
