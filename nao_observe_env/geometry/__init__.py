"""NumPy-only facts and maths of the scene: NAO's numbers, the camera, arm kinematics, the
layout, the ball's colours, the movements, episode plans, the gaze frame and analytic
observations. May import: hpcommon (and numpy)."""
