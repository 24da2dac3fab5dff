"""The hold hypothesis: a predictor weighed against "the object stays where it was".

A forward model fills in a hidden object by moving it where the model predicts. On a
movement it has learned, that prediction is far better than leaving the object where it was
last seen. On a movement it has never seen, the prediction can be worse than that: trained on
a family of closed curves and shown a new one, a network recalls the move of some curve it
knows, and the ball on the paper's timing holds still three seconds of every four. Which of
the two to believe is a question the visible history answers: both have made a prediction of
every seen waypoint (the model its output, the hold hypothesis the last row seen when the
model stepped), and their squared errors are scored with the same forgetting as the
recogniser's bank.

:class:`HoldHypothesis` keeps the two scores and weighs them as
:func:`hprnnpb.inference.posterior.bank_weights` weighs the bank's rows (Gaussian errors of
the better one's variance, the likelihood tempered by ``tau`` steps), giving the model the
weight

    g = w_model / (w_model + w_hold).

The prediction is then the posterior mean of the two hypotheses' predictions. The model's is
y, its prediction of the next row (or, while the object is hidden, its fill-in); the hold
hypothesis's is s, the last row seen. So the prediction is

    y' = s + g (y - s).

The model itself runs as it would without the hold hypothesis, on its own fill-in, so its
score is that of its own predictions and the weight cannot feed back into them. Once the
model has predicted a few waypoints of a learned movement, its errors are a small fraction of
the moves and g is near 1. On a new movement g falls as far as the model's record is worse
than holding still. Early in an episode, with tau = 1, a single check can move g a long way,
and a model whose first predictions miss keeps a low g for a while even on a movement it
learned. g changes only at checked steps, so it is fixed while the object is hidden.

It is not in the paper. The online recogniser (``OnlineRecognizer(hold=tau)``) and the
baselines' streaming predictor (``StreamingPredictor(hold=tau)``) use it the same way; why it
is on for some shipped models: ``docs/results/design_notes.md`` ("The hold hypothesis").
"""

from __future__ import annotations

import numpy as np

from hprnnpb.inference.posterior import bank_weights, check_mixture

__all__ = ["HoldHypothesis"]


class HoldHypothesis:
    """The scores of a predictor and of the hold hypothesis on the checked steps, the
    model's weight between them (the module doc), and the rows the hold hypothesis predicts:
    the last row seen (:meth:`see`), and that row when the model last stepped
    (:meth:`stepped`), its prediction of the next checked row.

    :param tau: the likelihood's tempering in checked steps (> 0): larger, flatter weights
        (a checked step is a waypoint in event time, a row otherwise).
    :param memory: time constant of the forgetting sums, in checked steps; ``None`` never
        forgets (the recogniser passes its bank's ``memory``).

    Example:
        >>> import numpy as np
        >>> hold = HoldHypothesis(tau=1.0)
        >>> hold.weight()
        1.0
        >>> start = np.zeros(2)
        >>> hold.check(np.array([0.0, 0.1]), predicted=np.array([0.3, 0.1]), start=start)
        >>> round(hold.weight(), 3)  # the model missed by 0.3, holding still by 0.1
        0.018
        >>> hold.hedge(np.array([1.0, 1.0]), start).round(3).tolist()
        [0.018, 0.018]
    """

    def __init__(self, tau: float, memory: float | None = 400.0) -> None:
        tau_ = check_mixture(tau, "hold")
        if tau_ is None:
            raise ValueError("hold needs a tau; pass hold=None to the predictor to turn it off")
        self.tau = tau_
        if memory is not None and not (np.isfinite(memory) and memory > 0):
            raise ValueError(f"memory must be a positive number of steps or None, got {memory!r}")
        self.memory = None if memory is None else float(memory)
        self.reset()

    def reset(self) -> None:
        """Forget the history."""
        self._scores = np.zeros(2)  # the model's, the hold hypothesis's
        self._n_eff = 0.0
        self._g = 1.0  # the weight, which changes only at a check
        self._seen: np.ndarray | None = None  # the last row seen
        self._from: np.ndarray | None = None  # that row when the model last stepped

    def see(self, row: np.ndarray) -> None:
        """A row was seen (kept as a copy): where the hold hypothesis puts the object now."""
        self._seen = np.array(row, dtype=np.float64)

    def stepped(self) -> None:
        """The model made a prediction of the next checked row: the hold hypothesis's is the
        last row seen."""
        self._from = self._seen

    def check(
        self, observed: np.ndarray, predicted: np.ndarray, start: np.ndarray | None = None
    ) -> None:
        """Score one checked step: the ``observed`` row against the model's ``predicted`` row
        and against ``start``, the hold hypothesis's prediction (default: the last row seen
        when the model stepped, :meth:`stepped`)."""
        start = self._from if start is None else start
        if start is None:
            raise ValueError("check needs a start: no row was seen before the model stepped")
        x = np.asarray(observed, dtype=np.float64)
        errors = np.array(
            [((x - predicted) ** 2).sum(), ((x - np.asarray(start, dtype=np.float64)) ** 2).sum()]
        )
        decay = 1.0 if self.memory is None else 1.0 - 1.0 / self.memory
        self._scores = decay * self._scores + errors
        self._n_eff = decay * self._n_eff + 1.0
        self._g = float(bank_weights(self._scores, self._n_eff, self.tau)[0])

    def weight(self) -> float:
        """g, the model's posterior weight against the hold hypothesis (1 before any check)."""
        return self._g

    def hedge(self, target: np.ndarray, start: np.ndarray | None = None) -> np.ndarray:
        """``start + g (target - start)``: the posterior mean of the model's prediction
        ``target`` (one row, or rows) and the hold hypothesis's ``start`` (default: the last
        row seen); ``target`` itself, not a copy, where g is 1."""
        g = self._g
        if g == 1.0:
            return target
        start = self._seen if start is None else np.asarray(start, dtype=np.float64)
        if start is None:
            raise ValueError("hedge needs a start: no row was seen yet")
        return start + g * (np.asarray(target, dtype=np.float64) - start)
