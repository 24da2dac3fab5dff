"""A simulated NAO observing another NAO move a coloured ball (PyBullet + Gymnasium)."""
