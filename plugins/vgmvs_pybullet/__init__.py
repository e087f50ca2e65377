"""PyBullet robots (Panda, Thor approximation), wrist camera and the declarative scene builder."""
