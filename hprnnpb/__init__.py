"""HP-RNNPB: the horizontal-product recurrent network with parametric bias units.

A PyTorch implementation of Zhong et al., "Sensorimotor integration of visual features and
movements with a horizontal-product RNNPB" (see ``shared/paper``). The library imports torch
and numpy only; it never imports a simulator or an RL stack.
"""

__version__ = "0.1.0"
