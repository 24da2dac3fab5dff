"""Online recognition: the HP-RNNPB as a streaming forward model (no simulator imports).

:class:`OnlineRecognizer` takes one encoded row per time step, or ``None`` when nothing is
seen, and returns a :class:`Prediction`: the filled-in estimate, the next row, rows
1..horizon ahead, the PB it currently believes, and how surprising the newest observation was.

While the object is seen the network runs teacher-forced and its PB is refined; while it is
hidden the network runs closed loop from its own predictions with the PB held (object
permanence), and recognition resumes when the object returns.

How it works
------------
1. **A bank of PB hypotheses scored on the whole history.** ``candidates`` (a grid over PB
   space by default, or e.g. the training PB table) each run the network alongside, batched
   in one NumPy step; each keeps an exponentially forgetting sum of its squared prediction
   errors (``memory`` steps): the score of a hypothesis is its error over everything seen.
2. **Local refinement of the working PB** (row 0 of the bank). The default, ``method="ekf"``,
   is an extended Kalman filter on rho: real-time recurrent learning carries d h / d rho and
   d y / d rho of the working row forward one step at a time (O(1) per step, the whole
   history in its covariance instead of a re-run window), and each observation's innovation
   against the prediction made for it corrects rho by Gauss-Newton (``ekf_prior``: the
   prior std of rho; ``ekf_noise``: the observation noise std; ``ekf_drift``: the random
   walk that lets rho follow a change). ``"gd"`` takes warm-started gradient steps of Eq.
   PB_recognition on the last ``window`` rows (``rho += lr sum delta^PB``) through the BPTT
   kernel of :mod:`hprnnpb.nn.kernels` (NumPy, no autograd); ``"adam"`` the same gradient
   with Adam steps; ``"none"`` no refinement. When a fixed hypothesis explains the history
   clearly better (its score below ``1 - switch_margin`` times the working one's), the
   working PB jumps to it.
3. **Event time, for data that move and then hold** (``timing``,
   :mod:`hprnnpb.inference.timing`): a model trained on the waypoints steps once a cycle, at
   the phase a :class:`~hprnnpb.inference.timing.PhaseTracker` finds in the stream, and the
   rows in between follow the move profile learned from the data; the bank and the EKF
   score the network's waypoint predictions.
4. **No prediction before evidence.** Until one of the network's predictions has been
   checked against an observation, nothing is known of the PB: the working PB is only its
   start (the PB table's mean), which predicts none of the trained movements (shipped
   paper-timing model, development episodes: a one-step error of 6.0 px over the first
   cycle, against 0.9 px for holding the row). So until then ``next`` and ``ahead`` hold
   the last row. Without a timing that is the first step only; with one, the first cycle.
5. **Filling in with the bank's posterior mean** (``mixture``, off by default; a checkpoint
   may turn it on for its model, :func:`hprnnpb.inference.posterior.recognition_of`). While
   the object is hidden, the prediction the estimate follows is the mean of every
   hypothesis's prediction, weighted by how well each explained the history
   (:func:`hprnnpb.inference.posterior.bank_weights`), instead of the
   working row's alone. The working row still runs closed loop from the estimate, and
   ``ahead`` continues from it with the working row.
6. **Weighing the network against the object's holding still** (``hold``, off by default;
   a checkpoint may turn it on, as for ``mixture``). Each checked prediction is scored
   against the observation twice: the network's, and the hold hypothesis's (the last row
   seen when the network stepped); the first is not, since it was held back (4.). ``next``,
   ``ahead`` and, while hidden, the estimate are then the posterior mean of the network's
   and of the last row seen (:mod:`hprnnpb.inference.hold`), and the surprise is measured
   against that ``next``. Under a lesion (which needs a timing here), the rows scored and
   held lose the lesioned stream's factor, as the held row of 4. does. The network runs as
   it would without ``hold``, on its own fill-in. Once the network has predicted a few
   waypoints well its weight is near 1; on a movement it never saw it falls as far as
   holding still has predicted better. Early in an episode a single check can move it a
   long way (the design notes measure this on the paper's movements).

Every step runs the NumPy kernels of :mod:`hprnnpb.nn.kernels` on float64 copies of the
folded weights. Why each part is as it is, with the measurements that chose it:
``docs/results/design_notes.md`` ("The online recogniser"); its speed:
``docs/results/speed.md``.
"""

from __future__ import annotations

import functools
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from hpcommon.checks import ArgumentTypeError, check_positive, is_int
from hprnnpb.inference.hold import HoldHypothesis
from hprnnpb.inference.lesion import lesioned, lesioned_row
from hprnnpb.inference.posterior import (
    RECOGNITION_DEFAULTS,
    bank_weights,
    check_recognition,
    recognition_of,
)
from hprnnpb.inference.surprise import split_surprise
from hprnnpb.inference.surprise import surprise as whole_surprise
from hprnnpb.inference.timing import DwellTiming, dwell_timing_of, phase_tracker_for
from hprnnpb.nn.folded import FoldedWeights
from hprnnpb.nn.functional import lecun_tanh, lecun_tanh_derivative, tanh_slope
from hprnnpb.nn.kernels import readout, rollout_backward, rollout_forward, step
from hprnnpb.nn.model import HPRNNPB
from hprnnpb.nn.pb import PB

if TYPE_CHECKING:  # the checkpoint layer sits above this one
    from hprnnpb.io.checkpoint import Checkpoint

__all__ = [
    "MAX_TABLE",
    "ONLINE_METHODS",
    "OnlineRecognizer",
    "Prediction",
    "checkpoint_defaults",
    "default_candidates",
    "spread_rows",
]

#: Refinement methods of :class:`OnlineRecognizer`.
ONLINE_METHODS: tuple[str, ...] = ("ekf", "gd", "adam", "none")
_ADAM_BETAS = (0.9, 0.999)
#: The most rows of a PB table that join the bank (:meth:`OnlineRecognizer.with_table`).
MAX_TABLE = 40


@dataclass(frozen=True)
class Prediction:
    """What :meth:`OnlineRecognizer.step` returns for one time step.

    :ivar estimate: (2k,) the observation when one was given, the filled-in value when not
        (object permanence); zeros before anything was ever seen.
    :ivar next: (2k,) the prediction of the next row (the last row, held, until one of the
        network's predictions has been checked against an observation).
    :ivar ahead: (horizon, 2k) rows 1..horizon ahead (``ahead[0]`` is ``next``).
    :ivar surprise: squared error, summed over all 2k features, between the newest observation
        and the ``next`` predicted for it one step earlier (0 when hidden, and at the
        first observation after a reset).
    :ivar hidden: whether this step had no observation.
    :ivar rho: the working PB's internal values, (n_pb_dorsal + n_pb_ventral,), rho^d first.
    :ivar n_pb_dorsal: how many of them are rho^d.
    :ivar surprise_what: the part of the surprise that is about *what* was seen: how
        differently the observation and its prediction spread over the colour layers
        (:func:`hprnnpb.inference.surprise.split_surprise`, in [0, 2]; 0 when hidden).
    :ivar surprise_where: the part about *where*: the squared distance between the seen
        (u, v) and the predicted (u, v), each summed over the colour layers, so whatever the
        colour and however the prediction spreads over the layers (0 when hidden).
    :ivar pb_shift_d: how far PB^d (which feeds the ventral, "what" layer) moved in this step:
        the norm of the change of its activations f(rho^d).
    :ivar pb_shift_v: the same for PB^v (which feeds the dorsal, "where" layer).
    :ivar pb: the working PB as a one-row :class:`~hprnnpb.PB` (made on first access).
    :ivar pb_values: its activations f(rho), PB^d then PB^v (Eq. PB-trans).
    """

    estimate: np.ndarray
    next: np.ndarray
    ahead: np.ndarray
    surprise: float
    hidden: bool
    rho: np.ndarray
    n_pb_dorsal: int
    surprise_what: float = 0.0
    surprise_where: float = 0.0
    pb_shift_d: float = 0.0
    pb_shift_v: float = 0.0

    @functools.cached_property
    def pb(self) -> PB:
        """The working PB, one row."""
        rho = torch.from_numpy(self.rho[None].copy())
        return PB(rho[:, : self.n_pb_dorsal], rho[:, self.n_pb_dorsal :])

    @property
    def pb_values(self) -> np.ndarray:
        """PB activations f(rho), PB^d then PB^v."""
        return lecun_tanh(self.rho)


def spread_rows(points: np.ndarray, n: int) -> np.ndarray:
    """Indices of ``n`` rows of ``points`` (N, d) spread over them: farthest-point sampling
    from the row nearest the mean (deterministic; all rows, in order, when N <= n)."""
    points = np.asarray(points, dtype=float)
    if len(points) <= n:
        return np.arange(len(points))
    chosen = [int(np.argmin(((points - points.mean(0)) ** 2).sum(1)))]
    dist = ((points - points[chosen[0]]) ** 2).sum(1)
    while len(chosen) < n:
        chosen.append(int(np.argmax(dist)))
        dist = np.minimum(dist, ((points - points[chosen[-1]]) ** 2).sum(1))
    return np.sort(np.array(chosen))


def checkpoint_defaults(metadata: Mapping[str, Any]) -> dict[str, Any]:
    """The :class:`OnlineRecognizer` keywords a checkpoint's metadata sets for its model: the
    dwell timing (:func:`hprnnpb.inference.timing.dwell_timing_of`), the streams' means (for a
    lesion) and the recognition settings it records
    (:func:`hprnnpb.inference.posterior.recognition_of`). :meth:`OnlineRecognizer.from_checkpoint`
    and the env wrapper take them as defaults."""
    return {
        "timing": dwell_timing_of(metadata),
        "stream_means": metadata.get("stream_means"),
        **recognition_of(metadata),
    }


def default_candidates(model: HPRNNPB, per_dim: int = 7, limit: float = 2.5) -> PB:
    """A grid of ``per_dim`` values of rho in [-limit, limit] per PB unit (for up to 3 PB
    units in all; above that a seeded uniform sample of ``per_dim ** 2`` points)."""
    c = model.config
    dims = c.n_pb_dorsal + c.n_pb_ventral
    axis = np.linspace(-limit, limit, per_dim)
    if dims <= 3:
        grid = np.stack(np.meshgrid(*[axis] * dims, indexing="ij"), -1).reshape(-1, dims)
    else:
        grid = np.random.default_rng(0).uniform(-limit, limit, (per_dim**2, dims))
    return PB(torch.tensor(grid[:, : c.n_pb_dorsal]), torch.tensor(grid[:, c.n_pb_dorsal :]))


class OnlineRecognizer:
    """Streaming recognition and prediction with a trained HP-RNNPB (see the module doc).

    :param model: a trained network (read once; later changes to it are not seen).
    :param window: a, the number of recent rows the refinement's cost covers (Eq.
        PB_recognition).
    :param updates_per_step: refinement updates per observed step.
    :param lr: gamma of ``"gd"``, the step size of ``"adam"``.
    :param horizon: rows predicted ahead.
    :param method: ``"ekf"`` (default), ``"gd"``, ``"adam"`` or ``"none"`` (bank only); see
        the module doc.
    :param candidates: fixed PB hypotheses scored on the whole history (default:
        :func:`default_candidates`); an empty bank is not allowed.
    :param memory: time constant (steps) of the hypotheses' forgetting error sums; ``None``
        never forgets.
    :param switch_margin: the working PB jumps to a hypothesis whose score is below ``1 -
        switch_margin`` times its own.
    :param pb: the working PB after :meth:`reset` (default: the candidates' mean rho).
    :param ekf_prior: ``"ekf"``: prior standard deviation of rho (after each reset or jump).
    :param ekf_noise: ``"ekf"``: observation noise standard deviation (image units).
    :param ekf_drift: ``"ekf"``: standard deviation of rho's random walk per step (how fast
        the PB may follow a change of movement or colour).
    :param timing: a move-then-hold timing learned with the model
        (:func:`hprnnpb.inference.timing.fit_dwell_timing`; the model was then trained on its
        :meth:`~hprnnpb.inference.timing.DwellTiming.event_rows`, the waypoints): a
        :class:`~hprnnpb.inference.timing.PhaseTracker` follows the stream's phase, the network
        steps at phase 0 (a move's start) to predict the next waypoint, and the estimate, ``next``
        and ``ahead`` move along the timing's profile towards it in between; the PB is scored and
        refined on the waypoints. ``None`` (the default): the network steps every step.
    :param lesion: ``None``, ``"dorsal"`` or ``"ventral"``: that stream's output held at its
        mean over the training data while the other runs as trained; with a timing, the
        held row loses that stream's factor too (:mod:`hprnnpb.inference.lesion`, which
        says what is clamped and why).
    :param stream_means: ``{"x_d": ..., "x_v": ...}``, the streams' mean outputs over the
        training data, and with a timing ``"what"`` and ``"where"``
        (:func:`hprnnpb.inference.lesion.stream_means`), which a lesion needs
        (:meth:`from_checkpoint` reads them from the metadata).
    :param mixture: ``None`` (default): while hidden, the estimate follows the working row's
        prediction. A number tau of steps: it follows the bank's posterior mean, the
        likelihood tempered by tau (:func:`hprnnpb.inference.posterior.bank_weights`; the
        module doc, 5.). :meth:`from_checkpoint` takes the checkpoint's choice.
    :param hold: ``None`` (default): the predictions are the network's. A number tau of
        checked steps: they are the posterior mean of the network's and the hold
        hypothesis's, the likelihood tempered by tau (:mod:`hprnnpb.inference.hold`; the
        module doc, 6.). :meth:`from_checkpoint` takes the checkpoint's choice.

    Example:
        >>> import numpy as np
        >>> from hprnnpb import HPRNNPB, HPConfig
        >>> from hprnnpb.inference.online import OnlineRecognizer
        >>> rec = OnlineRecognizer(HPRNNPB(HPConfig(), seed=0), horizon=3)
        >>> p = rec.step(np.array([0.4, 0.5, 0.0, 0.0]))
        >>> p.next.shape, p.ahead.shape, p.hidden
        ((4,), (3, 4), False)
        >>> rec.step(None).hidden
        True
    """

    def __init__(
        self,
        model: HPRNNPB,
        *,
        window: int = 20,
        updates_per_step: int = 1,
        lr: float = 0.05,
        horizon: int = 5,
        method: str = "ekf",
        candidates: PB | None = None,
        memory: float | None = 400.0,
        switch_margin: float = 0.1,
        pb: PB | None = None,
        ekf_prior: float = 0.5,
        ekf_noise: float = RECOGNITION_DEFAULTS["ekf_noise"],
        ekf_drift: float = RECOGNITION_DEFAULTS["ekf_drift"],
        timing: DwellTiming | None = None,
        lesion: str | None = None,
        stream_means: Mapping[str, Any] | None = None,
        mixture: float | None = None,
        hold: float | None = None,
    ) -> None:
        if not isinstance(model, HPRNNPB):
            raise ArgumentTypeError(f"model must be an HPRNNPB, got {type(model).__name__}")
        for name, value, low in (
            ("window", window, 2),
            ("updates_per_step", updates_per_step, 0),
            ("horizon", horizon, 1),
        ):
            if not is_int(value):
                raise ArgumentTypeError(f"{name} must be an int, got {value!r}")
            if value < low:
                raise ValueError(f"{name} must be >= {low}, got {value}")
        if not isinstance(method, str):
            raise ArgumentTypeError(f"method must be a str, got {method!r}")
        if method not in ONLINE_METHODS:
            raise ValueError(f"method must be one of {ONLINE_METHODS}, got {method!r}")
        self.lr = check_positive("lr", lr)
        if memory is not None:
            check_positive("memory", memory)
        if not (isinstance(switch_margin, int | float) and 0.0 <= switch_margin < 1.0):
            raise ValueError(f"switch_margin must be in [0, 1), got {switch_margin!r}")
        self.window, self.updates_per_step, self.horizon = (
            int(window),
            int(updates_per_step),
            int(horizon),
        )
        self.method = method
        self.memory = None if memory is None else float(memory)
        self.switch_margin = float(switch_margin)
        self.ekf_prior = check_positive("ekf_prior", ekf_prior)
        # the settings a checkpoint may record, checked as recognition_of checks them
        self.ekf_noise = check_recognition("ekf_noise", ekf_noise)
        self.ekf_drift = check_recognition("ekf_drift", ekf_drift)
        self.mixture = check_recognition("mixture", mixture)
        self.hold = check_recognition("hold", hold)
        self._hold = None if self.hold is None else HoldHypothesis(self.hold, self.memory)
        if lesion is not None and self.hold is not None and timing is None:
            raise ValueError(
                f"lesion={lesion!r} with hold needs a timing: without one there is no held row "
                "to keep the lesioned stream out of the hold hypothesis's prediction"
            )
        self._phase = phase_tracker_for(timing)
        self.timing = timing
        self.config = model.config
        self.lesion = lesion
        self._load_weights(model)
        self._w = lesioned(self._w, lesion, stream_means)
        self._row_means: Mapping[str, Any] = {}
        if lesion is not None and timing is not None:
            missing = [k for k in ("what", "where") if k not in (stream_means or {})]
            if missing:
                raise ValueError(
                    f"lesion={lesion!r} with a timing needs stream_means {missing} (the "
                    "training rows' mean what and where, for the held row); re-run "
                    "`nao-observe add-stream-means CHECKPOINT` on a model made before them"
                )
            self._row_means = dict(stream_means or {})
            for key, width in (("what", model.config.n_features), ("where", 2)):
                shape = np.shape(self._row_means[key])
                if shape != (width,):
                    raise ValueError(f"stream_means[{key!r}] must have {width} values, got {shape}")
        bank = default_candidates(model) if candidates is None else candidates
        if not isinstance(bank, PB):
            raise ArgumentTypeError(f"candidates must be a PB or None, got {type(bank).__name__}")
        if len(bank) == 0:
            raise ValueError("candidates must hold at least one PB row")
        self._candidates = self._rho_of(bank, "candidates")
        self._initial = None if pb is None else self._rho_of(pb, "pb")
        if self._initial is not None and len(self._initial) != 1:
            raise ValueError(f"pb must be one PB row, got {len(self._initial)}")
        self.reset()

    @classmethod
    def with_table(
        cls, model: HPRNNPB, table: PB | None, *, max_table: int = MAX_TABLE, **kwargs: object
    ) -> OnlineRecognizer:
        """A recogniser whose bank is the default grid plus a PB table (e.g. the PB learned
        for each training sequence) and whose start is the table's mean rho.

        This is how :class:`~nao_observe_env.wrappers.ForwardModelObservation` and the
        benchmarks build it from a checkpoint's ``fit_result.pb``.

        :param max_table: a longer table (a model pretrained on a movement family has one
            row per sequence) joins the bank as ``max_table`` of its rows, spread over it
            (:func:`spread_rows`): each bank row costs time at every step, and past about
            100 rows NumPy's BLAS splits the bank's product over threads, which costs more
            than it saves on a busy machine. The start is still the whole table's mean.
        """
        if table is not None:
            table = table.to(dtype=torch.float64)
            rows = table
            if len(table) > check_positive("max_table", max_table):
                keep = spread_rows(torch.cat([table.rho_d, table.rho_v], 1).numpy(), max_table)
                rows = PB(table.rho_d[keep], table.rho_v[keep])
            kwargs.setdefault("candidates", PB.cat([default_candidates(model), rows]))
            kwargs.setdefault(
                "pb", PB(table.rho_d.mean(0, keepdim=True), table.rho_v.mean(0, keepdim=True))
            )
        return cls(model, **kwargs)  # type: ignore[arg-type]

    @classmethod
    def from_checkpoint(cls, checkpoint: Checkpoint, **kwargs: object) -> OnlineRecognizer:
        """:meth:`with_table` for a loaded checkpoint (``hprnnpb.load``): its model, its PB
        table, and the dwell timing its metadata records
        (:func:`hprnnpb.inference.timing.dwell_timing_of`), and the recognition settings it
        records for its model (:func:`hprnnpb.inference.posterior.recognition_of`); keywords
        override them."""
        model = getattr(checkpoint, "model", None)
        table = getattr(getattr(checkpoint, "fit_result", None), "pb", None)
        metadata = getattr(checkpoint, "metadata", None)
        if not (
            isinstance(model, HPRNNPB) and isinstance(table, PB) and isinstance(metadata, dict)
        ):
            raise ArgumentTypeError(
                f"checkpoint must be what hprnnpb.load returns, got {type(checkpoint).__name__}"
            )
        for key, value in checkpoint_defaults(metadata).items():
            kwargs.setdefault(key, value)
        return cls.with_table(model, table, **kwargs)

    # -- set-up ----------------------------------------------------------------------------
    def _rho_of(self, pb: PB, name: str) -> np.ndarray:
        c = self.config
        if pb.rho_d.shape[1] != c.n_pb_dorsal or pb.rho_v.shape[1] != c.n_pb_ventral:
            raise ValueError(
                f"{name} has PB widths ({pb.rho_d.shape[1]}, {pb.rho_v.shape[1]}); the model "
                f"needs ({c.n_pb_dorsal}, {c.n_pb_ventral})"
            )
        rho = torch.cat([pb.rho_d, pb.rho_v], dim=1).detach().cpu().double().numpy()
        return np.ascontiguousarray(rho)

    def _load_weights(self, model: HPRNNPB) -> None:
        """Float64 NumPy copies of the folded weights (:meth:`FoldedWeights.arrays`)."""
        self._w = FoldedWeights.arrays(model)
        self._H = self._w.A.shape[0]

    def _const(self, rho: np.ndarray) -> np.ndarray:
        """Eq. input's per-sequence constant, folded: (K, H) for rho (K, n_pb)."""
        return self._w.constant(lecun_tanh(rho))

    def _step(self, u: np.ndarray, h: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One network step for a batch: inputs u (K, 2k), states h (K, H), constants c."""
        return step(u, h, c, self._w)

    # -- API -------------------------------------------------------------------------------
    def reset(self, pb: PB | None = None) -> None:
        """Forget the history; start from ``pb`` (one row) or the constructor's default."""
        if pb is not None:
            rho0 = self._rho_of(pb, "pb")
            if len(rho0) != 1:
                raise ValueError(f"pb must be one PB row, got {len(rho0)}")
        elif self._initial is not None:
            rho0 = self._initial
        else:
            rho0 = self._candidates.mean(axis=0, keepdims=True)
        self._rho = np.concatenate([rho0, self._candidates]).copy()  # row 0: the working PB
        k = len(self._rho)
        self._c = self._const(self._rho)
        self._h = np.zeros((k, self._H))
        self._y = np.zeros((k, self.config.n_io))  # each row's prediction of the next input
        self._score = np.zeros(k)
        if self._hold is not None:
            self._hold.reset()
        self._n_eff = 0.0  # the effective number of scored steps (the scores' forgetting)
        self._seen = False
        self._stepped = False  # whether the network has made a prediction since the reset
        self._checked = False  # whether one of them has been checked against an observation
        self._next = np.zeros(self.config.n_io)  # the prediction of the next row
        self._free = self._next  # the same, the network's own (``_next`` without ``hold``)
        self._start = np.zeros(self.config.n_io)  # the row the network last stepped from
        if self._phase is not None:
            self._phase.reset()
        self._buffer: deque[tuple[np.ndarray, bool]] = deque()
        self._h_start = np.zeros((1, self._H))
        self._y_start = np.zeros((1, self.config.n_io))
        self._adam_m = np.zeros(self._rho.shape[1])
        self._adam_v = np.zeros(self._rho.shape[1])
        self._adam_t = 0
        self._pb_cache: PB | None = None
        n_pb = self._rho.shape[1]
        self._S = np.zeros((self._H, n_pb))  # d h(t) / d rho of the working row (RTRL)
        self._J = np.zeros((self.config.n_io, n_pb))  # d y(t) / d rho
        self._P = np.eye(n_pb) * self.ekf_prior**2
        self._pb_before = lecun_tanh(self._rho[0])  # PB activations after the last step

    @property
    def pb(self) -> PB:
        """The working PB (one row)."""
        if self._pb_cache is None:
            rho = torch.from_numpy(self._rho[:1].copy())
            n1 = self.config.n_pb_dorsal
            self._pb_cache = PB(rho[:, :n1], rho[:, n1:])
        return self._pb_cache

    def step(self, observation: np.ndarray | None) -> Prediction:
        """Consume one time step: an encoded (2k,) row, or ``None`` for "nothing seen".

        :raises ValueError: for a row of the wrong shape or with NaN / inf (the state is
            then unchanged).
        """
        hidden = observation is None
        width = self.config.n_io
        if not hidden:
            x = np.asarray(observation, dtype=np.float64).reshape(-1)
            if x.shape != (width,):
                raise ValueError(
                    f"observation must be a ({width},) row or None, got shape "
                    f"{np.shape(observation)}"
                )
            if not np.isfinite(x).all():
                raise ValueError("observation contains NaN or inf")
        j = 0  # the step's phase: the network steps at phase 0 (every step without a timing)
        if self._phase is not None:
            self._phase.observe(None if hidden else x)
            j = self._phase.phase
        if not self._seen and hidden:  # nothing known yet: nothing to fill in
            self._advance()
            zeros = np.zeros(width)
            return Prediction(
                zeros,
                zeros,
                np.zeros((self.horizon, width)),
                0.0,
                True,
                self._rho[0].copy(),
                self.config.n_pb_dorsal,
            )
        current = self._free if hidden else x  # this step's row: seen, or the network's own
        surprise = what = where = 0.0
        if not hidden and self._seen:
            surprise = whole_surprise(x, self._next)
            what, where = split_surprise(x, self._next)
            if j == 0 and self._stepped:  # the network's prediction of this row: score it
                errors = ((x - self._y) ** 2).sum(axis=1)
                decay = 1.0 if self.memory is None else 1.0 - 1.0 / self.memory
                self._score = decay * self._score + errors
                if self._hold is not None and self._checked:  # the module doc, 6.
                    held = self._held  # under a lesion: what the lesioned recogniser can see
                    self._hold.check(held(x), held(self._y[0]))
                self._n_eff = decay * self._n_eff + 1.0
                self._checked = True
                if self.method == "ekf":
                    self._ekf_update(x - self._y[0])
        if not hidden and self._hold is not None:  # a lesion holds its stream's factor
            self._hold.see(self._held(x))
        if j == 0:
            # Hidden: the working row runs closed loop from the estimate (its own prediction,
            # moved along the profile), every other hypothesis from its own prediction.
            if hidden and self._stepped:
                feed = self._y.copy()
                feed[0] = current
            elif hidden:  # no prediction yet (seen first at another phase): the estimate
                feed = np.broadcast_to(current, self._y.shape)
            else:
                feed = np.broadcast_to(x, self._y.shape)
            self._h, self._y = self._step(feed, self._h, self._c)
            if self.method == "ekf":
                # Hidden with a timing, the fed-back row is the prediction moved along the
                # profile from a partly seen cycle: d row / d rho is taken as J (approximate).
                self._propagate(fed_back=hidden)
            self._remember(current, observed=not hidden)
            self._start = np.array(current, dtype=np.float64)
            if self._hold is not None:  # its prediction of the next waypoint: the last row seen
                self._hold.stepped()
            self._stepped = True
            if (
                not hidden
                and self.method in ("gd", "adam")
                and self.updates_per_step > 0
                and len(self._buffer) >= 2
            ):
                self._refine()
            if not hidden:
                self._maybe_switch()
        self._seen = True
        if self._checked:
            target = self._y[0]
            if hidden and self.mixture is not None:  # the module doc, 5.
                target = bank_weights(self._score, self._n_eff, self.mixture) @ self._y
            self._free = self._along(current, j, target, self._start)
            ahead = self._ahead()
        else:  # no evidence on the PB yet (module doc, 4.): hold the row
            self._free = np.array(self._held(current), dtype=np.float64)
            ahead = np.repeat(self._free[None], self.horizon, axis=0)
        filled = self._next if hidden else x  # what was predicted for this step, when hidden
        self._next = self._free
        if self._hold is not None:  # the module doc, 6.
            self._next = self._hold.hedge(self._free)
            ahead = self._hold.hedge(ahead)
        self._advance()
        n1 = self.config.n_pb_dorsal
        pb_now = lecun_tanh(self._rho[0])
        shift = pb_now - self._pb_before
        self._pb_before = pb_now
        return Prediction(
            estimate=np.array(filled, dtype=np.float64),
            next=self._next.copy(),
            ahead=ahead,
            surprise=surprise,
            hidden=hidden,
            rho=self._rho[0].copy(),
            n_pb_dorsal=n1,
            surprise_what=what,
            surprise_where=where,
            pb_shift_d=float(np.linalg.norm(shift[:n1])),
            pb_shift_v=float(np.linalg.norm(shift[n1:])),
        )

    # -- internals -------------------------------------------------------------------------
    def _remember(self, row: np.ndarray, observed: bool) -> None:
        """Append a row to the refinement window; advance the window's start state."""
        self._buffer.append((np.array(row, dtype=np.float64), observed))
        if len(self._buffer) > self.window:
            old, old_observed = self._buffer.popleft()
            u = old[None] if old_observed else self._y_start
            self._h_start, self._y_start = self._step(u, self._h_start, self._c[:1])

    def _window_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        rows = np.stack([r for r, _ in self._buffer])[:, None, :]
        keep = np.array([[float(o)] for _, o in self._buffer])
        return rows, keep

    def _window_forward(self, rows: np.ndarray, keep: np.ndarray, c: np.ndarray):
        return rollout_forward(rows, keep, self._w, c, self._h_start, self._y_start)

    def _refine(self) -> None:
        """``updates_per_step`` steps of Eq. PB_recognition on the window, then re-run it."""
        rows, keep = self._window_arrays()
        targets_ok = keep[1:, 0] > 0  # a target exists where the next row was observed
        rho = self._rho[:1].copy()
        for _ in range(self.updates_per_step):
            c = self._const(rho)
            _, h, xd, xv, y = self._window_forward(rows, keep, c)
            g_y = np.zeros_like(y)
            g_y[:-1, 0] = (y[:-1, 0] - rows[1:, 0]) * targets_ok[:, None]
            ga = rollout_backward(g_y, None, keep, h, xd, xv, self._w)[0]
            grad_c = ga.sum(axis=0)  # (1, H): dC/dc
            grad = (grad_c @ self._w.B) * lecun_tanh_derivative(rho)  # dC/drho = -sum delta^PB
            rho = rho - self._update(grad[0])
        self._rho[0] = rho[0]
        self._c[0] = self._const(rho)[0]
        _, h, _, _, y = self._window_forward(rows, keep, self._c[:1])
        self._h[0], self._y[0] = h[-1, 0], y[-1, 0]
        self._pb_cache = None

    def _propagate(self, fed_back: bool) -> None:
        """RTRL: carry d h / d rho and d y / d rho of the working row through one step."""
        nd, w = self.config.n_dorsal, self._w
        h = self._h[0]
        drive = w.A @ self._S + w.B * lecun_tanh_derivative(self._rho[0])
        if fed_back:  # the input was the previous output, which depends on rho too
            drive = drive + w.W @ self._J
        self._S = tanh_slope(h)[:, None] * drive
        xd, xv = readout(h, w)
        self._J = xv[:, None] * (w.U_d @ self._S[:nd]) + xd[:, None] * (w.U_v @ self._S[nd:])

    def _ekf_update(self, innovation: np.ndarray) -> None:
        """Extended Kalman filter on rho (Gauss-Newton on the whole history, forgetting by
        the drift ``ekf_drift``): the innovation of this step's observation against the
        prediction made for it, through J = d y / d rho."""
        J, P = self._J, self._P + np.eye(len(self._P)) * self.ekf_drift**2
        S_inn = J @ P @ J.T + np.eye(len(J)) * self.ekf_noise**2
        K = np.linalg.solve(S_inn, J @ P).T
        delta = K @ innovation
        self._P = (np.eye(len(P)) - K @ J) @ P
        self._rho[0] += delta
        self._c[0] = self._const(self._rho[:1])[0]
        self._h[0] += self._S @ delta  # first-order correction of the state to the new rho
        self._pb_cache = None

    def _update(self, grad: np.ndarray) -> np.ndarray:
        if self.method == "gd":  # Eq. PB_recognition: rho += gamma sum delta^PB
            return self.lr * grad
        b1, b2 = _ADAM_BETAS
        self._adam_t += 1
        self._adam_m = b1 * self._adam_m + (1 - b1) * grad
        self._adam_v = b2 * self._adam_v + (1 - b2) * grad * grad
        m_hat = self._adam_m / (1 - b1**self._adam_t)
        v_hat = self._adam_v / (1 - b2**self._adam_t)
        return self.lr * m_hat / (np.sqrt(v_hat) + 1e-8)

    def _maybe_switch(self) -> None:
        """Jump the working PB to a fixed hypothesis that explains the history clearly
        better; the refinement window restarts from there."""
        best = 1 + int(np.argmin(self._score[1:]))
        if self._score[best] >= (1.0 - self.switch_margin) * self._score[0]:
            return
        self._rho[0], self._c[0] = self._rho[best], self._c[best]
        self._h[0], self._y[0], self._score[0] = self._h[best], self._y[best], self._score[best]
        self._buffer.clear()
        self._h_start, self._y_start = self._h[:1].copy(), self._y[:1].copy()
        self._adam_m[:] = 0.0
        self._adam_v[:] = 0.0
        self._adam_t = 0
        self._S[:] = 0.0
        self._J[:] = 0.0
        self._P = np.eye(len(self._P)) * self.ekf_prior**2
        self._pb_cache = None

    def _advance(self) -> None:
        if self._phase is not None:
            self._phase.advance()

    def _along(self, row: np.ndarray, j: int, target: np.ndarray, start: np.ndarray) -> np.ndarray:
        """The row after ``row`` (at phase ``j``): the network's prediction without a timing;
        with one, ``row`` moved on by this step's share of the way from ``start`` to the
        predicted waypoint ``target``."""
        if self.timing is None:
            return target.copy()
        return self.timing.along(self._held(row), j, target, self._held(start))

    def _held(self, row: np.ndarray) -> np.ndarray:
        """``row`` carried on without the network: with a timing and a lesion it loses the
        lesioned stream's factor (:func:`~hprnnpb.inference.lesion.lesioned_row`); otherwise
        ``row`` itself (no copy: this runs at every step)."""
        if self.lesion is not None and self.timing is not None:
            return lesioned_row(row, self.lesion, self._row_means)
        return row

    def _ahead(self) -> np.ndarray:
        """Rows 1..horizon ahead: the working row's closed loop from its current state (with
        a timing, the network steps at the phases 0 ahead and the rows move along the
        profile in between)."""
        out = np.empty((self.horizon, self.config.n_io))
        h, y, start, row = self._h[:1], self._y[:1], self._start, self._free
        out[0] = row
        for i in range(1, self.horizon):
            j = 0 if self._phase is None else self._phase.phase_ahead(i)
            if j == 0:
                h, y = self._step(row[None], h, self._c[:1])
                start = row
            row = self._along(row, j, y[0], start)
            out[i] = row
        return out

    def __repr__(self) -> str:
        return (
            f"OnlineRecognizer(window={self.window}, updates_per_step={self.updates_per_step}, "
            f"lr={self.lr}, horizon={self.horizon}, method={self.method!r}, "
            f"candidates={len(self._candidates)}, memory={self.memory}, "
            f"timing={self.timing!r}, lesion={self.lesion!r}, mixture={self.mixture}, "
            f"hold={self.hold})"
        )
