"""The settings of one training run: :class:`FitConfig` (and :class:`EarlyStop`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

from hpcommon.checks import ArgumentTypeError, check_non_negative, check_positive, is_int
from hpcommon.settings import Settings, check_field, setting

__all__ = [
    "CLOSED_LOOP_MODES",
    "FINALIST_CRITERIA",
    "OPTIMIZERS",
    "RESTART_CRITERIA",
    "EarlyStop",
    "FitConfig",
    "check_early_stop",
]

#: Optimizers of :func:`hprnnpb.fit`.
OPTIMIZERS: tuple[str, ...] = ("adam", "paper")


#: How :func:`hprnnpb.fit` picks among restarts (:attr:`FitConfig.restarts`).
RESTART_CRITERIA: tuple[str, ...] = ("auto", "assignment", "cost")


#: How :func:`hprnnpb.fit` picks among finished finalists (:attr:`FitConfig.finalist_criterion`).
FINALIST_CRITERIA: tuple[str, ...] = ("recognition", "closed_loop")


#: How :class:`FitConfig.closed_loop` feeds outputs back during training.
CLOSED_LOOP_MODES: tuple[str, ...] = ("windows", "steps")


@dataclass(frozen=True)
class EarlyStop:
    """When to stop before ``epochs``.

    :param target_loss: stop once the epoch's cost C (summed over sequences) is <= this.
    :param patience: stop after this many epochs without an improvement of ``min_delta``.
    :param min_delta: the improvement that resets the patience counter.
    """

    target_loss: float | None = None
    patience: int | None = None
    min_delta: float = 0.0

    def __post_init__(self) -> None:
        if self.target_loss is None and self.patience is None:
            raise ValueError("EarlyStop needs target_loss or patience")
        check_early_stop("EarlyStop", self.target_loss, self.patience, self.min_delta)


def check_early_stop(
    owner: str, target_loss: float | None, patience: int | None, min_delta: float
) -> None:
    if target_loss is not None:
        check_field(owner, "target_loss", float, target_loss)
        if not math.isfinite(target_loss):
            raise ValueError(f"target_loss must be a finite number, got {target_loss}")
    if patience is not None:
        if not is_int(patience):
            raise ArgumentTypeError(f"patience must be a positive int, got {patience!r}")
        if patience <= 0:
            raise ValueError(f"patience must be a positive int, got {patience!r}")
    check_field(owner, "min_delta", float, min_delta)
    check_non_negative("min_delta", min_delta)


@dataclass(frozen=True)
class FitConfig(Settings):
    """Settings of one training run of :func:`hprnnpb.fit` (learning mode).

    Everything that changes what training computes is here; :func:`~hprnnpb.fit` takes the
    run-time extras (progress bar, callback, training checkpoints) as keywords.

    The defaults are the recipe that self-organises the PB most reliably here: Adam, input
    noise 0.05, a Gaussian prior on rho (``pb_decay=0.01``: recognition and the closed
    loop), a prior against covariance of PB^d and PB^v (``pb_decorrelation=5``), 8 restarts
    screened for 1000 epochs by the PB assignment (colour on PB^d; the worse 4 stop after
    500, ``restart_halving``), the 3 best of them
    trained to the end (``restart_finalists=3``) with Adam's rates falling to a tenth over
    the last half of the epochs (``lr_anneal=0.5``), and the training data choosing among
    them (``finalist_criterion="recognition"``).

    How each part was chosen, with every candidate and the seeds it was measured on:
    ``docs/results/self_organisation.md``.

    :param optimizer: ``"adam"``, or ``"paper"``: the "Learning mode" section exactly
        (per-weight adaptive rates starting at 1e-3 dorsal / 1e-5 ventral, PB by Eq.
        PB-error; ``lr``, ``pb_lr`` and ``ventral_lr_scale`` are unused).
    :param epochs: maximum number of epochs (full-batch updates).
    :param seed: seeds the run's own random generator (noise, dropout, closed-loop windows)
        and the restarts' initialisations, so a run is reproducible; torch's global generator
        is left alone. With restarts, vary this seed (not only the model's) to vary a run:
        every restart after the first draws its weights from it.
    :param lr: Adam step size of the weights.
    :param pb_lr: Adam step size of rho.
    :param ventral_lr_scale: Adam's rate of the ventral-stream weights is ``lr`` times this.
    :param input_noise: std of Gaussian noise added to the *present* input coordinates (the
        non-zero layers) afresh every epoch; targets stay clean. Not in the paper.
    :param input_dropout: probability that an input frame is blanked (all zeros: "no ball
        seen") afresh every epoch, targets unchanged. Not in the paper.
    :param closed_loop: share of the input steps (after the first) fed back from the network's
        own previous output instead of the data, drawn afresh every epoch; 0 is plain
        teacher forcing. Not in the paper (which evaluates closed loop).
    :param closed_loop_mode: ``"windows"``: the fed-back steps come in runs whose lengths are
        drawn uniformly from ``closed_loop_span`` (like an occlusion); ``"steps"``: each
        step independently (scheduled sampling).
    :param closed_loop_span: (shortest, longest) run of fed-back steps in ``"windows"`` mode.
    :param closed_loop_warmup: share of ``epochs`` over which the fed-back share grows linearly
        from 0 to ``closed_loop``: a network that cannot yet predict learns little from
        its own outputs, so it first learns teacher-forced.
    :param lr_anneal: share of ``epochs``, at the end, over which Adam's step sizes (the
        weights' and rho's) fall linearly from their values to ``lr_anneal_floor`` times
        them (0: constant rates). The restarts' screening epochs keep the full rates when
        this share fits after them. The paper's optimizer (no Adam) ignores it. Not in the
        paper.
    :param lr_anneal_floor: the rates' factor at the last epoch of ``lr_anneal``.
    :param grad_clip: scale the weights' gradient (all of it, one norm) down to this norm when
        it is larger (``None``: no clipping); rho is not clipped. Closed-loop runs can
        produce rare huge gradients that this keeps from derailing Adam.
    :param pb_decay: lambda of a zero-mean Gaussian prior on the PB internal values: the
        training cost gains ``0.5 * lambda * sum rho^2`` (the loss history still records Eq.
        energy C alone). Not in the paper (PV-RNN's KL term plays this role).
    :param pb_decorrelation: weight of a disentangling prior: the training cost gains this
        times the summed squared covariance, across the sequences, of PB^d and PB^v
        (:func:`hprnnpb.nn.cost.pb_cross_covariance`; the loss history still records C
        alone). Not in the paper.
    :param cold_windows: weight of a cold-start loss: each epoch every sequence also gives
        one window of ``cold_window_span`` steps at a random place, run from a zero context
        with the sequence's PB, and the training cost gains this times its Eq. energy (the
        loss history still records C alone). From a cold context the input alone does not
        say how the object will move, so the PB has to; teacher forcing over whole sequences
        lets the context carry that instead. Not in the paper.
    :param cold_window_span: the cold-start windows' length in steps (>= 2).
    :param pb_v_delay: a PB learning-rate schedule: PB^v (which feeds the dorsal, "where"
        layer) is held at its start for this many epochs while PB^d (which feeds the
        ventral, "what" layer) learns, so the property learned first settles on PB^d. Not
        in the paper.
    :param pb_gamma_max: with ``optimizer="paper"``, an upper bound of Eq. PB-error's rate
        gamma = M_gamma |mean delta^PB|; ``None`` is the rule as printed, whose step is
        quadratic in the error and diverges (see :func:`hprnnpb.training.optim.pb_learning_step`).
    :param restarts: how many initialisations to train for ``restart_epochs`` each (the
        model as given, then weights re-drawn with seeds derived from ``seed``); the best by
        ``restart_criterion`` on the TRAINING data goes on to ``epochs`` (which count its
        screening epochs). 1, or ``epochs <= restart_epochs``: a single run of the model as
        given. Not in the paper.
    :param restart_epochs: screening epochs per restart.
    :param restart_criterion: ``"assignment"`` (labels ``"where,what"``: the PB table that
        best puts "what" on PB^d, which feeds the ventral layer, and "where" on PB^v;
        :func:`hprnnpb.evaluation.scores.assignment_score`), ``"cost"`` (the lowest Eq. energy C),
        or ``"auto"``: assignment when the labels read "where,what" with two values each, cost
        otherwise.
    :param restart_finalists: how many of the best screened restarts train to ``epochs``
        (one after the other); the one kept is, with the assignment criterion, one whose
        trained PB puts "what" on PB^d and "where" on PB^v (preferably both with separation
        scores above 1), and among those (or all, with the cost criterion) the one with the
        lowest worst per-unit closed-loop MSE of
        generating each TRAINING sequence from its PB and first step
        (:func:`hprnnpb.evaluation.scores.closed_loop_worst`), or of the PB re-recognised from it
        (``finalist_criterion``). At most ``restarts`` of them train; 1: the screening's
        best alone. Not in the paper.
    :param restart_halving: screen in two rounds (successive halving): every restart trains
        ``restart_epochs // 2`` epochs and is scored, and only the better half (at least
        ``restart_finalists``) trains on to ``restart_epochs``; the others keep their
        half-way score. Where the better half holds the full screening's finalists, the
        result is bitwise that of ``restart_halving=False`` (it did for every development
        seed measured, see ``docs/results/self_organisation.md``). Not in the paper.
    :param finalist_criterion: how the finished finalists are compared after the
        assignment: ``"recognition"`` recognises every TRAINING sequence afresh (from
        rho = 0, as a new recording would be; :func:`hprnnpb.evaluation.scores.recognised_worst`)
        and prefers the finalist whose recognised PB give the labels of the nearest trained
        class centroid for the most sequences, then the lowest worst per-unit closed-loop
        MSE generated from those recognised PB; ``"closed_loop"`` generates from the
        trained PB instead (no recognition). Not in the paper.
    :param target_loss: stop once the epoch's cost C is <= this (``None``: never).
    :param patience: stop after this many epochs without an improvement of ``min_delta``.
    :param min_delta: the improvement that resets the patience counter.
    :param max_seconds: wall-clock cap; training stops (early) when reached.
    :param stop_on_divergence: when the cost becomes NaN or inf, end training, put back the
        weights and PB of the lowest-cost epoch (``FitResult.diverged``) instead of
        raising ``FloatingPointError``. Either way no update uses a non-finite cost.

    Example:
        >>> from hprnnpb import FitConfig
        >>> FitConfig(epochs=500).replace(lr=1e-3).lr
        0.001
    """

    #: What a key missing from a stored config meant (it was written before the field
    #: existed): the behaviour those runs had, not today's default.
    _MISSING_MEANS: ClassVar[dict[str, Any]] = {
        "pb_decorrelation": 0.0,
        "restart_finalists": 1,
        "finalist_criterion": "closed_loop",
        "lr_anneal": 0.0,
        "cold_windows": 0.0,
        "restart_halving": False,
    }

    optimizer: str = setting("adam", "optimizer ('paper': the paper's rule exactly)", OPTIMIZERS)
    epochs: int = setting(3000, "maximum number of epochs (full-batch updates)")
    seed: int = setting(0, "seed of the run's random generator (noise, dropout, windows)")
    lr: float = setting(3e-3, "Adam step size of the weights")
    pb_lr: float = setting(0.1, "Adam step size of the PB internal values rho")
    ventral_lr_scale: float = setting(1.0, "ventral-stream Adam rate = lr x this")
    input_noise: float = setting(0.05, "std of noise on the present input coordinates")
    input_dropout: float = setting(0.0, "probability that an input frame is blanked")
    closed_loop: float = setting(0.0, "share of input steps fed back from the network's output")
    closed_loop_mode: str = setting(
        "windows", "fed-back steps in runs ('windows') or one by one", CLOSED_LOOP_MODES
    )
    closed_loop_span: tuple[int, int] = setting((5, 40), "shortest and longest fed-back run")
    closed_loop_warmup: float = setting(
        0.0, "share of the epochs over which closed_loop ramps up from 0 (teacher forcing)"
    )
    lr_anneal: float = setting(0.5, "share of the epochs, at the end, over which Adam's rates fall")
    lr_anneal_floor: float = setting(0.1, "the rates' factor at the end of lr_anneal")
    grad_clip: float | None = setting(None, "clip the weights' gradient norm to this (None: off)")
    pb_decay: float = setting(0.01, "weight of a Gaussian prior on rho: 0.5 x this x sum rho^2")
    pb_decorrelation: float = setting(
        5.0, "weight of a prior on the squared covariance of PB^d and PB^v over sequences"
    )
    cold_windows: float = setting(
        0.0, "weight of the loss on random windows run from a zero context (0: off)"
    )
    cold_window_span: int = setting(10, "steps per cold-start window")
    pb_v_delay: int = setting(0, "epochs before PB^v starts to learn (PB^d learns from the start)")
    pb_gamma_max: float | None = setting(
        None, "'paper' optimizer: upper bound of the PB rate gamma (None: as printed)"
    )
    restarts: int = setting(8, "initialisations tried; the best on the training data goes on")
    restart_epochs: int = setting(1000, "epochs each restart trains before the choice")
    restart_finalists: int = setting(
        3, "best screened restarts that train to the end; the training data pick one"
    )
    restart_halving: bool = setting(
        True, "screening in two rounds: the worse half of the restarts stops half-way"
    )
    finalist_criterion: str = setting(
        "recognition",
        "which finished finalist is kept: closed loop from re-recognised or from trained PB",
        FINALIST_CRITERIA,
    )
    restart_criterion: str = setting(
        "auto",
        "how restarts are chosen: PB assignment (labels 'where,what'), lowest cost, or auto",
        RESTART_CRITERIA,
    )
    target_loss: float | None = setting(None, "stop once the cost C is <= this")
    patience: int | None = setting(None, "stop after this many epochs without improvement")
    min_delta: float = setting(0.0, "improvement that resets the patience counter")
    max_seconds: float | None = setting(None, "wall-clock cap in seconds")
    stop_on_divergence: bool = setting(
        False, "on a non-finite cost, keep the lowest-cost epoch instead of raising"
    )

    def __post_init__(self) -> None:
        self._check_types()
        name = "FitConfig"
        if self.optimizer not in OPTIMIZERS:
            raise ValueError(f"optimizer must be one of {OPTIMIZERS}, got {self.optimizer!r}")
        if self.epochs <= 0:
            raise ValueError(f"epochs must be a positive int, got {self.epochs!r}")
        if self.seed < 0:
            raise ValueError(f"seed must be an int >= 0, got {self.seed!r}")
        for rate in ("lr", "pb_lr", "ventral_lr_scale"):
            check_positive(rate, getattr(self, rate))
        check_non_negative("input_noise", self.input_noise)
        if not 0.0 <= self.input_dropout < 1.0:
            raise ValueError(f"input_dropout must be in [0, 1), got {self.input_dropout}")
        if not 0.0 <= self.closed_loop <= 1.0:
            raise ValueError(f"closed_loop must be in [0, 1], got {self.closed_loop}")
        if self.closed_loop_mode not in CLOSED_LOOP_MODES:
            raise ValueError(
                f"closed_loop_mode must be one of {CLOSED_LOOP_MODES}, "
                f"got {self.closed_loop_mode!r}"
            )
        if not 0.0 <= self.closed_loop_warmup <= 1.0:
            raise ValueError(f"closed_loop_warmup must be in [0, 1], got {self.closed_loop_warmup}")
        lo, hi = self.closed_loop_span
        if not 1 <= lo <= hi:
            raise ValueError(f"closed_loop_span must be 1 <= shortest <= longest, got {(lo, hi)}")
        if not 0.0 <= self.lr_anneal <= 1.0:
            raise ValueError(f"lr_anneal must be in [0, 1], got {self.lr_anneal}")
        if not 0.0 <= self.lr_anneal_floor <= 1.0:
            raise ValueError(f"lr_anneal_floor must be in [0, 1], got {self.lr_anneal_floor}")
        if self.grad_clip is not None:
            check_positive("grad_clip", self.grad_clip)
        if self.pb_gamma_max is not None:
            check_positive("pb_gamma_max", self.pb_gamma_max)
        check_non_negative("pb_decay", self.pb_decay)
        check_non_negative("pb_decorrelation", self.pb_decorrelation)
        check_non_negative("cold_windows", self.cold_windows)
        if self.cold_window_span < 2:
            raise ValueError(f"cold_window_span must be >= 2, got {self.cold_window_span}")
        if self.pb_v_delay < 0:
            raise ValueError(f"pb_v_delay must be >= 0, got {self.pb_v_delay}")
        if self.restarts < 1 or self.restart_epochs < 1:
            raise ValueError(
                f"restarts and restart_epochs must be >= 1, got {self.restarts}, "
                f"{self.restart_epochs}"
            )
        if self.restart_finalists < 1:
            raise ValueError(f"restart_finalists must be >= 1, got {self.restart_finalists}")
        if self.finalist_criterion not in FINALIST_CRITERIA:
            raise ValueError(
                f"finalist_criterion must be one of {FINALIST_CRITERIA}, "
                f"got {self.finalist_criterion!r}"
            )
        if self.restart_criterion not in RESTART_CRITERIA:
            raise ValueError(
                f"restart_criterion must be one of {RESTART_CRITERIA}, "
                f"got {self.restart_criterion!r}"
            )
        check_early_stop(name, self.target_loss, self.patience, self.min_delta)
        if self.max_seconds is not None and not (
            math.isfinite(self.max_seconds) and self.max_seconds > 0
        ):
            raise ValueError(
                f"max_seconds must be positive and finite, or None, got {self.max_seconds}"
            )

    def replace(self, **changes: Any) -> FitConfig:
        """A copy with some fields changed (validated like a new config)."""
        return self.from_dict({**self.to_dict(), **changes})

    @property
    def early_stop(self) -> EarlyStop | None:
        """The early-stop rule, or ``None`` when neither target_loss nor patience is set."""
        if self.target_loss is None and self.patience is None:
            return None
        return EarlyStop(self.target_loss, self.patience, self.min_delta)
