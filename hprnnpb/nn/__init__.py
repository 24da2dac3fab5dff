"""The network and its equations: :class:`HPRNNPB`, PB, the cost, the kernels behind the fast
paths and the literal reference. May import: hprnnpb.paper, hpcommon (and torch, numpy)."""
