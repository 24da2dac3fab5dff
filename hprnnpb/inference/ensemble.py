"""Several forward models recognised side by side, their predictions averaged (not in the
paper, whose recognition runs one network).

Networks trained on the same data from different seeds learn the movements they were
trained on about equally well and differ on the ones they never saw: each fills in a new
movement wrong in its own way. The mean of their predictions then errs less than a typical
one of them, as the bank's posterior mean does over PB hypotheses within one network
(:mod:`hprnnpb.inference.posterior`). :class:`EnsembleRecognizer` runs one
:class:`~hprnnpb.inference.online.OnlineRecognizer` per network on the same stream. Each
member recognises its own PB, scores its own bank and fills in from its own estimate. The
estimate, the next-step prediction and the rows ahead it gives are the members' means, and
its surprise is scored against that mean next-step prediction.

Each member costs one recogniser's step, so an ensemble of K costs about K times one
network's time (``docs/results/speed.md``). What it buys on the long tracking id is measured
in ``docs/results/design_notes.md`` ("An ensemble of forward models").
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hprnnpb.inference.online import OnlineRecognizer, Prediction
from hprnnpb.inference.surprise import split_surprise
from hprnnpb.inference.surprise import surprise as whole_surprise
from hprnnpb.nn.config import HPConfig

__all__ = ["EnsembleRecognizer", "recognizer_of"]


class EnsembleRecognizer:
    """The mean of several online recognisers' predictions on one stream (see the module doc).

    :param members: the recognisers, one per network; at least one, every one a
        :class:`~hprnnpb.inference.online.OnlineRecognizer` of the same row width and horizon.
        They are reset together (:meth:`reset`), and no member should be stepped elsewhere.
    :raises ValueError: for no members, or members that read rows of different widths or
        predict different horizons.
    :raises TypeError: for a member that is not an ``OnlineRecognizer``.

    The :class:`~hprnnpb.inference.online.Prediction` of :meth:`step`:
    ``estimate``, ``next`` and ``ahead`` are the members' means. ``surprise`` and its
    what / where parts compare the observation with the mean ``next`` given one step earlier
    (0 while hidden and at the first observation after a reset). ``rho``, ``n_pb_dorsal``
    and the PB shifts are the first member's: each network has its own PB space, so their
    PB values cannot be averaged.

    Example:
        >>> import numpy as np
        >>> from hprnnpb import HPRNNPB, HPConfig
        >>> from hprnnpb.inference.ensemble import EnsembleRecognizer
        >>> from hprnnpb.inference.online import OnlineRecognizer
        >>> nets = [HPRNNPB(HPConfig(n_features=1, n_dorsal=4, n_ventral=4), seed=s)
        ...         for s in (0, 1)]
        >>> ensemble = EnsembleRecognizer([OnlineRecognizer(net) for net in nets])
        >>> p = ensemble.step(np.array([0.5, 0.5]))
        >>> q = ensemble.step(None)  # hidden: the members' mean fill-in
        >>> q.hidden, q.estimate.shape
        (True, (2,))
    """

    def __init__(self, members: Sequence[OnlineRecognizer]) -> None:
        members = list(members)
        if not members:
            raise ValueError("an ensemble needs at least one member recogniser, got none")
        for i, member in enumerate(members):
            if not isinstance(member, OnlineRecognizer):
                raise TypeError(
                    f"ensemble member {i} must be an OnlineRecognizer, got {type(member).__name__}"
                )
        first = members[0]
        for i, member in enumerate(members[1:], start=1):
            if member.config.n_io != first.config.n_io:
                raise ValueError(
                    f"ensemble member {i} reads rows of width {member.config.n_io}, member 0 "
                    f"of width {first.config.n_io}: every member must serve the same stream"
                )
            if member.horizon != first.horizon:
                raise ValueError(
                    f"ensemble member {i} predicts {member.horizon} rows ahead, member 0 "
                    f"{first.horizon}: give every member the same horizon"
                )
        self.members: tuple[OnlineRecognizer, ...] = tuple(members)
        self._next: np.ndarray | None = None  # the mean next, once a row has been seen

    @property
    def config(self) -> HPConfig:
        """The first member's network configuration (every member reads the same rows)."""
        return self.members[0].config

    @property
    def horizon(self) -> int:
        """Rows predicted ahead (every member's)."""
        return self.members[0].horizon

    def reset(self) -> None:
        """Start every member on a new stream."""
        for member in self.members:
            member.reset()
        self._next = None

    def step(self, observation: np.ndarray | None) -> Prediction:
        """Consume one time step (as :meth:`OnlineRecognizer.step`) in every member.

        :raises ValueError: for a row of the wrong shape or with NaN / inf; no member is
            then advanced (the first member checks the row before any state changes, and
            every member reads rows of its width).
        """
        found = [member.step(observation) for member in self.members]
        first = found[0]
        hidden = first.hidden
        next_ = np.mean([p.next for p in found], axis=0)
        surprise = what = where = 0.0
        if not hidden and self._next is not None:
            x = np.asarray(observation, dtype=np.float64).reshape(-1)
            surprise = whole_surprise(x, self._next)
            what, where = split_surprise(x, self._next)
        if not hidden or self._next is not None:  # nothing seen yet: nothing predicted
            self._next = next_
        return Prediction(
            estimate=np.mean([p.estimate for p in found], axis=0),
            next=next_.copy(),
            ahead=np.mean([p.ahead for p in found], axis=0),
            surprise=surprise,
            hidden=hidden,
            rho=first.rho,
            n_pb_dorsal=first.n_pb_dorsal,
            surprise_what=what,
            surprise_where=where,
            pb_shift_d=first.pb_shift_d,
            pb_shift_v=first.pb_shift_v,
        )

    def __repr__(self) -> str:
        return f"EnsembleRecognizer({len(self.members)} members: {self.members[0]!r}, ...)"


def recognizer_of(members: Sequence[OnlineRecognizer]) -> OnlineRecognizer | EnsembleRecognizer:
    """The recogniser of one network or several: a single member as it is (no ensemble's
    bookkeeping), more as an :class:`EnsembleRecognizer` (which checks them)."""
    members = list(members)
    return members[0] if len(members) == 1 else EnsembleRecognizer(members)
