"""The PyBullet scene: one client, the robots, the ball and the screen. May import:
nao_observe_env.geometry, hpcommon (and pybullet)."""
