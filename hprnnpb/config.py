"""Configurations: the network's sizes (:class:`HPConfig`) and a training run (:class:`FitConfig`).

Both are frozen dataclasses validated in ``__post_init__`` (``TypeError`` for a wrong type,
``ValueError`` for a wrong value) and convert to and from plain dicts, so they can be saved in
checkpoints and JSON. Every field carries its help text in its metadata: the command lines
(:mod:`hprnnpb.cli`) build their options from them, so defaults and help live in one place.
"""

from __future__ import annotations

import math
import numbers
import types
import typing
from dataclasses import MISSING, asdict, dataclass, field, fields
from typing import Any, ClassVar, TypeVar

from hprnnpb import paper
from hprnnpb.validation import check_nonnegative, check_rate, is_int

__all__ = [
    "CLOSED_LOOP_MODES",
    "FINALIST_CRITERIA",
    "OPTIMIZERS",
    "RESTART_CRITERIA",
    "EarlyStop",
    "FitConfig",
    "HPConfig",
    "field_help",
]

#: Optimizers of :func:`hprnnpb.fit`.
OPTIMIZERS: tuple[str, ...] = ("adam", "paper")
#: How :func:`hprnnpb.fit` picks among restarts (:attr:`FitConfig.restarts`).
RESTART_CRITERIA: tuple[str, ...] = ("auto", "assignment", "cost")
#: How :func:`hprnnpb.fit` picks among finished finalists (:attr:`FitConfig.finalist_criterion`).
FINALIST_CRITERIA: tuple[str, ...] = ("recognition", "closed_loop")
#: How :class:`FitConfig.closed_loop` feeds outputs back during training.
CLOSED_LOOP_MODES: tuple[str, ...] = ("windows", "steps")

_C = TypeVar("_C")


def _opt(default: Any, help: str, choices: tuple[str, ...] | None = None) -> Any:
    """A dataclass field with its help text (and allowed values), read by the CLIs."""
    return field(default=default, metadata={"help": help, "choices": choices})


def field_help(cls: type, name: str) -> str:
    """The help text of field ``name`` of a config class."""
    for f in fields(cls):
        if f.name == name:
            return str(f.metadata.get("help", ""))
    raise KeyError(name)


def _type_name(hint: Any) -> str:
    return getattr(hint, "__name__", str(hint))


def _check_field(owner: str, name: str, hint: Any, value: Any) -> Any:
    """Check ``value`` against the annotation ``hint``; returns it normalised (int / float).

    Supports ``int``, ``float``, ``bool``, ``str``, ``tuple[int, int]`` and ``X | None``.
    """
    args = typing.get_args(hint)
    if typing.get_origin(hint) in (typing.Union, types.UnionType) and type(None) in args:
        if value is None:
            return None
        (hint,) = [a for a in args if a is not type(None)]
    if hint is bool:
        if not isinstance(value, bool):
            raise TypeError(f"{owner}.{name} must be a bool, got {value!r}")
        return value
    if hint is int:
        if not is_int(value):
            raise TypeError(f"{owner}.{name} must be an int, got {value!r}")
        return int(value)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise TypeError(f"{owner}.{name} must be a number, got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise TypeError(f"{owner}.{name} must be a str, got {value!r}")
        return value
    if typing.get_origin(hint) is tuple:
        if isinstance(value, str) or not isinstance(value, tuple | list):
            raise TypeError(f"{owner}.{name} must be a tuple, got {value!r}")
        items = typing.get_args(hint)
        if len(value) != len(items):
            raise ValueError(f"{owner}.{name} must have {len(items)} items, got {value!r}")
        return tuple(
            _check_field(owner, f"{name}[{i}]", h, v)
            for i, (h, v) in enumerate(zip(items, value, strict=True))
        )
    raise TypeError(f"{owner}.{name}: unsupported annotation {_type_name(hint)}")


class _Config:
    """Validation of annotated fields and plain-dict conversion, shared by the configs."""

    def _check_types(self) -> None:
        hints = typing.get_type_hints(type(self))
        for f in fields(self):  # type: ignore[arg-type]
            value = _check_field(type(self).__name__, f.name, hints[f.name], getattr(self, f.name))
            object.__setattr__(self, f.name, value)

    def to_dict(self) -> dict[str, Any]:
        """A plain dict (for checkpoints and JSON)."""
        return asdict(self)  # type: ignore[call-overload]

    @classmethod
    def from_dict(cls: type[_C], data: dict[str, Any]) -> _C:
        """Inverse of :meth:`to_dict`; unknown keys are an error. A key missing from
        ``data`` (a file written before the field existed) takes the value that reproduces
        what that run did (``_MISSING_MEANS``), else the default."""
        if not isinstance(data, dict):
            raise TypeError(f"{cls.__name__}.from_dict needs a dict, got {type(data).__name__}")
        known = {f.name for f in fields(cls)}  # type: ignore[arg-type]
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(
                f"unknown {cls.__name__} keys {unknown}; expected a subset of {sorted(known)}"
            )
        value = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
        legacy = {k: v for k, v in getattr(cls, "_MISSING_MEANS", {}).items() if k not in value}
        return cls(**legacy, **value)

    @classmethod
    def defaults(cls) -> dict[str, Any]:
        """Every field's default value."""
        return {
            f.name: f.default
            for f in fields(cls)  # type: ignore[arg-type]
            if f.default is not MISSING
        }


@dataclass(frozen=True)
class HPConfig(_Config):
    """Sizes of an HP-RNNPB network (defaults: the paper's Table "Network parameters").

    :param n_features: k, the number of feature (colour filter) layers. Input and output both
        have ``2 * k`` units: one (u, v) image-coordinate pair per layer.
    :param n_dorsal: size of the dorsal ("where") hidden layer, n_d.
    :param n_ventral: size of the ventral ("what") hidden layer, n_v.
    :param n_pb_dorsal: n_1, size of PB^d, which feeds the *ventral* layer through Wbar^v.
    :param n_pb_ventral: n_2, size of PB^v, which feeds the *dorsal* layer through Wbar^d.
    :param bias: add hidden biases ``b_d, b_v`` and output biases ``c_d, c_v``. The paper has
        none (``False``).

    Example:
        >>> from hprnnpb import HPConfig
        >>> HPConfig(n_features=2).n_io
        4
    """

    n_features: int = _opt(2, "k, feature (colour filter) layers; input = output = 2k units")
    n_dorsal: int = _opt(paper.N_DORSAL, "dorsal ('where') hidden units, n_d")
    n_ventral: int = _opt(paper.N_VENTRAL, "ventral ('what') hidden units, n_v")
    n_pb_dorsal: int = _opt(paper.N_PB_1, "PB^d units (feed the ventral layer)")
    n_pb_ventral: int = _opt(paper.N_PB_2, "PB^v units (feed the dorsal layer)")
    bias: bool = _opt(False, "add hidden and output biases (the paper has none)")

    def __post_init__(self) -> None:
        self._check_types()
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name != "bias" and value <= 0:
                raise ValueError(f"HPConfig.{f.name} must be positive, got {value}")

    @property
    def n_io(self) -> int:
        """Input size = output size = 2k."""
        return 2 * self.n_features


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
        _check_early_stop("EarlyStop", self.target_loss, self.patience, self.min_delta)


def _check_early_stop(
    owner: str, target_loss: float | None, patience: int | None, min_delta: float
) -> None:
    if target_loss is not None:
        _check_field(owner, "target_loss", float, target_loss)
        if not math.isfinite(target_loss):
            raise ValueError(f"target_loss must be a finite number, got {target_loss}")
    if patience is not None:
        if not is_int(patience):
            raise TypeError(f"patience must be a positive int, got {patience!r}")
        if patience <= 0:
            raise ValueError(f"patience must be a positive int, got {patience!r}")
    _check_field(owner, "min_delta", float, min_delta)
    check_nonnegative("min_delta", min_delta)


@dataclass(frozen=True)
class FitConfig(_Config):
    """Settings of one training run of :func:`hprnnpb.fit` (learning mode).

    Everything that changes what training computes is here; :func:`~hprnnpb.fit` takes the
    run-time extras (progress bar, callback, training checkpoints) as keywords.

    The defaults are the recipe chosen on the project's development seeds (10-39, then
    checked on 40-49 and on new shapes with 10-15; the evaluation seeds 0-9 were run once
    per recipe, after), E38:
    Adam, input noise 0.05, a Gaussian prior on rho (``pb_decay=0.01``: recognition and the
    closed loop), a prior against covariance of PB^d and PB^v (``pb_decorrelation=5``: the
    movement unit stops carrying part of the colour), 8 restarts screened for 1000 epochs by
    the PB assignment (colour on PB^d), the 3 best of them trained to the end
    (``restart_finalists=3``) with Adam's rates falling to a tenth over the last half of
    the epochs (``lr_anneal=0.5``: the closed loop), and the training data choosing among
    them (``finalist_criterion="recognition"``: the intended assignment with both
    separation scores above 1, then the training sequences recognised afresh as new
    recordings would be, the fewest recognition errors and the lowest closed-loop error
    from what was recognised).

    Every candidate is reported in ``docs/results/self_organisation.md``.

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
        (:func:`hprnnpb.cost.pb_cross_covariance`; the loss history still records C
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
        quadratic in the error and diverges (see :func:`hprnnpb.optim.pb_learning_step`).
    :param restarts: how many initialisations to train for ``restart_epochs`` each (the
        model as given, then weights re-drawn with seeds derived from ``seed``); the best by
        ``restart_criterion`` on the TRAINING data goes on to ``epochs`` (which count its
        screening epochs). 1, or ``epochs <= restart_epochs``: a single run of the model as
        given. Not in the paper.
    :param restart_epochs: screening epochs per restart.
    :param restart_criterion: ``"assignment"`` (labels ``"where,what"``: the PB table that
        best puts "what" on PB^d, which feeds the ventral layer, and "where" on PB^v;
        :func:`hprnnpb.learning.assignment_score`), ``"cost"`` (the lowest Eq. energy C), or
        ``"auto"``: assignment when the labels read "where,what" with two values each, cost
        otherwise.
    :param restart_finalists: how many of the best screened restarts train to ``epochs``
        (one after the other); the one kept is, with the assignment criterion, one whose
        trained PB puts "what" on PB^d and "where" on PB^v (preferably both with separation
        scores above 1), and among those (or all, with the cost criterion) the one with the
        lowest worst per-unit closed-loop MSE of
        generating each TRAINING sequence from its PB and first step
        (:func:`hprnnpb.learning.closed_loop_worst`), or of the PB re-recognised from it
        (``finalist_criterion``). At most ``restarts`` of them train; 1: the screening's
        best alone. Not in the paper.
    :param finalist_criterion: how the finished finalists are compared after the
        assignment: ``"recognition"`` recognises every TRAINING sequence afresh (from
        rho = 0, as a new recording would be; :func:`hprnnpb.learning.recognised_worst`)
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
    }

    optimizer: str = _opt("adam", "optimizer ('paper': the paper's rule exactly)", OPTIMIZERS)
    epochs: int = _opt(3000, "maximum number of epochs (full-batch updates)")
    seed: int = _opt(0, "seed of the run's random generator (noise, dropout, windows)")
    lr: float = _opt(3e-3, "Adam step size of the weights")
    pb_lr: float = _opt(0.1, "Adam step size of the PB internal values rho")
    ventral_lr_scale: float = _opt(1.0, "ventral-stream Adam rate = lr x this")
    input_noise: float = _opt(0.05, "std of noise on the present input coordinates")
    input_dropout: float = _opt(0.0, "probability that an input frame is blanked")
    closed_loop: float = _opt(0.0, "share of input steps fed back from the network's output")
    closed_loop_mode: str = _opt(
        "windows", "fed-back steps in runs ('windows') or one by one", CLOSED_LOOP_MODES
    )
    closed_loop_span: tuple[int, int] = _opt((5, 40), "shortest and longest fed-back run")
    closed_loop_warmup: float = _opt(
        0.0, "share of the epochs over which closed_loop ramps up from 0 (teacher forcing)"
    )
    lr_anneal: float = _opt(0.5, "share of the epochs, at the end, over which Adam's rates fall")
    lr_anneal_floor: float = _opt(0.1, "the rates' factor at the end of lr_anneal")
    grad_clip: float | None = _opt(None, "clip the weights' gradient norm to this (None: off)")
    pb_decay: float = _opt(0.01, "weight of a Gaussian prior on rho: 0.5 x this x sum rho^2")
    pb_decorrelation: float = _opt(
        5.0, "weight of a prior on the squared covariance of PB^d and PB^v over sequences"
    )
    cold_windows: float = _opt(
        0.0, "weight of the loss on random windows run from a zero context (0: off)"
    )
    cold_window_span: int = _opt(10, "steps per cold-start window")
    pb_v_delay: int = _opt(0, "epochs before PB^v starts to learn (PB^d learns from the start)")
    pb_gamma_max: float | None = _opt(
        None, "'paper' optimizer: upper bound of the PB rate gamma (None: as printed)"
    )
    restarts: int = _opt(8, "initialisations tried; the best on the training data goes on")
    restart_epochs: int = _opt(1000, "epochs each restart trains before the choice")
    restart_finalists: int = _opt(
        3, "best screened restarts that train to the end; the training data pick one"
    )
    finalist_criterion: str = _opt(
        "recognition",
        "which finished finalist is kept: closed loop from re-recognised or from trained PB",
        FINALIST_CRITERIA,
    )
    restart_criterion: str = _opt(
        "auto",
        "how restarts are chosen: PB assignment (labels 'where,what'), lowest cost, or auto",
        RESTART_CRITERIA,
    )
    target_loss: float | None = _opt(None, "stop once the cost C is <= this")
    patience: int | None = _opt(None, "stop after this many epochs without improvement")
    min_delta: float = _opt(0.0, "improvement that resets the patience counter")
    max_seconds: float | None = _opt(None, "wall-clock cap in seconds")
    stop_on_divergence: bool = _opt(
        False, "on a non-finite cost, keep the lowest-cost epoch instead of raising"
    )

    def __post_init__(self) -> None:
        self._check_types()
        name = "FitConfig"
        if self.optimizer not in OPTIMIZERS:
            raise ValueError(f"optimizer must be one of {OPTIMIZERS}, got {self.optimizer!r}")
        if self.epochs <= 0:
            raise ValueError(f"epochs must be a positive int, got {self.epochs!r}")
        for rate in ("lr", "pb_lr", "ventral_lr_scale"):
            check_rate(rate, getattr(self, rate))
        check_nonnegative("input_noise", self.input_noise)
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
            check_rate("grad_clip", self.grad_clip)
        if self.pb_gamma_max is not None:
            check_rate("pb_gamma_max", self.pb_gamma_max)
        check_nonnegative("pb_decay", self.pb_decay)
        check_nonnegative("pb_decorrelation", self.pb_decorrelation)
        check_nonnegative("cold_windows", self.cold_windows)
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
        _check_early_stop(name, self.target_loss, self.patience, self.min_delta)
        if self.max_seconds is not None and not self.max_seconds > 0:
            raise ValueError(f"max_seconds must be positive or None, got {self.max_seconds}")

    def replace(self, **changes: Any) -> FitConfig:
        """A copy with some fields changed (validated like a new config)."""
        return self.from_dict({**self.to_dict(), **changes})

    @property
    def early_stop(self) -> EarlyStop | None:
        """The early-stop rule, or ``None`` when neither target_loss nor patience is set."""
        if self.target_loss is None and self.patience is None:
            return None
        return EarlyStop(self.target_loss, self.patience, self.min_delta)
