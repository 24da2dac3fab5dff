"""Recognition mode: weights frozen, only PB adapts to an observed sequence."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from hpcommon.checks import check_positive, is_int
from hpcommon.progress import progress_bar
from hprnnpb.data.dataset import pad
from hprnnpb.nn.cost import energy
from hprnnpb.nn.model import HPRNNPB
from hprnnpb.nn.pb import PB
from hprnnpb.nn.threads import with_model_threads

__all__ = ["METHODS", "recognize"]

METHODS = ("gd", "adam", "lbfgs")


def _window_mask(mask: torch.Tensor, lengths: torch.Tensor, window: int | None) -> torch.Tensor:
    """Keep only the last ``window`` targets of each sequence (t = T-a .. T)."""
    if window is None:
        return mask
    steps = torch.arange(mask.shape[1], device=mask.device).unsqueeze(0)
    first = (lengths - 1 - window).clamp(min=0).unsqueeze(1)
    return mask * (steps >= first).to(mask.dtype)


@with_model_threads
def recognize(
    model: HPRNNPB,
    sequences: np.ndarray | torch.Tensor | Sequence[np.ndarray | torch.Tensor],
    *,
    window: int | None = None,
    init: PB | None = None,
    iterations: int = 300,
    lr: float = 0.05,
    method: str = "lbfgs",
    tol: float | None = 1e-5,
    return_history: bool = False,
    progress: bool = False,
    threads: int | None = None,
) -> PB | tuple[PB, np.ndarray]:
    """Find the PB that best explains observed sequences (Eq. PB_recognition).

    The network runs teacher-forced over each whole sequence; the cost is Eq. energy on the
    last ``window`` targets only, and only rho is updated. ``method="gd"`` is the paper's
    rule ``rho += gamma sum_{t=T-a}^{T} delta^PB`` with ``gamma = lr``; ``"adam"`` uses the
    same gradient with Adam steps, which converges in far fewer iterations; ``"lbfgs"`` is
    L-BFGS with a strong-Wolfe line search (``lr`` unused), which needs only a dozen or so
    cost evaluations for the few PB dimensions.

    :param model: a trained network (its weights are not changed).
    :param sequences: one (T, 2k) array or a list of them, recognised together in one batch:
        the cost is the sum over sequences, so their PBs do not interact, except that
        ``"lbfgs"`` shares one line search and curvature memory over the batch (its
        results match one-at-a-time recognition to about 1e-3) and ``tol`` is checked
        on the whole batch.
    :param window: a, the number of final targets in the cost; ``None`` uses them all (T = a,
        as in the paper's experiment).
    :param init: starting PB (warm start), N rows; default rho = 0.
    :param iterations: maximum number of updates.
    :param lr: gamma for ``"gd"``, the step size for ``"adam"``.
    :param method: ``"gd"``, ``"adam"`` or ``"lbfgs"``.
    :param tol: stop once no rho moved by more than ``tol`` in an update (``None``: never).
    :param progress: report progress over the iterations (:func:`hpcommon.progress.progress_bar`).
    :param threads: torch threads (default: one for small networks, as :func:`hprnnpb.fit`).
    :param return_history: also return rho after every update, shape (updates + 1, N,
        n_pb_d + n_pb_v) starting with ``init``, where updates <= ``iterations`` (fewer
        when ``tol`` stops early).

    :return: The recognised PB (N rows), and the history when asked.

    Example:
        >>> import numpy as np
        >>> from hprnnpb import HPRNNPB, HPConfig, recognize
        >>> model = HPRNNPB(HPConfig(n_dorsal=4, n_ventral=4), seed=0)
        >>> seq = np.tile([0.3, 0.5, 0.0, 0.0], (8, 1))
        >>> pb = recognize(model, seq, iterations=20)
        >>> len(pb), tuple(pb.rho_d.shape)
        (1, (1, 1))
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if not is_int(iterations) or iterations < 0:
        raise ValueError(f"iterations must be an int >= 0, got {iterations!r}")
    lr = check_positive("lr", lr)
    if window is not None and (not is_int(window) or window <= 0):
        raise ValueError(f"window must be a positive int or None, got {window!r}")
    if tol is not None and not tol >= 0:
        raise ValueError(f"tol must be >= 0 or None, got {tol}")
    if isinstance(sequences, np.ndarray | torch.Tensor) and sequences.ndim == 2:
        sequences = [sequences]
    batch = pad(list(sequences), dtype=model.dtype, device=model.device, width=model.config.n_io)
    n = batch.inputs.shape[0]
    if init is None:
        init = PB.zeros(n, model.config, dtype=model.dtype)
    if len(init) != n:
        raise ValueError(f"init holds {len(init)} PB rows for {n} sequences")
    init = init.to(dtype=model.dtype, device=model.device)
    rho_d = init.rho_d.detach().clone().requires_grad_(True)
    rho_v = init.rho_v.detach().clone().requires_grad_(True)
    mask = _window_mask(batch.mask, batch.lengths, window)
    params = [rho_d, rho_v]
    if method == "adam":
        opt: torch.optim.Optimizer = torch.optim.Adam(params, lr=lr)
    elif method == "gd":
        opt = torch.optim.SGD(params, lr=lr)
    else:  # one L-BFGS iteration per call; its curvature memory persists between calls
        opt = torch.optim.LBFGS(
            params,
            lr=1.0,
            max_iter=1,
            max_eval=25,
            tolerance_grad=1e-9,
            tolerance_change=1e-12,
            line_search_fn="strong_wolfe",
        )

    def closure() -> torch.Tensor:
        opt.zero_grad(set_to_none=True)
        outputs, _ = model(batch.inputs, PB(rho_d, rho_v))
        cost = energy(outputs, batch.targets, mask)
        if not bool(torch.isfinite(cost)):
            raise FloatingPointError(
                f"the recognition cost became {float(cost)}; lower lr or check the model"
            )
        cost.backward()
        return cost

    frozen = [p.requires_grad for p in model.parameters()]
    for p in model.parameters():
        p.requires_grad_(False)

    def snapshot() -> torch.Tensor:
        return torch.cat([rho_d, rho_v], dim=1).detach().cpu().clone()

    before = snapshot()
    history = [before]
    try:
        for _ in progress_bar(range(iterations), enabled=progress, desc="recognize"):
            opt.step(closure)
            now = snapshot()
            if return_history:
                history.append(now)
            if tol is not None and float((now - before).abs().max()) <= tol:
                break
            before = now
    finally:
        for p, flag in zip(model.parameters(), frozen, strict=True):
            p.requires_grad_(flag)
    pb = PB(rho_d, rho_v).detach()
    if return_history:
        return pb, torch.stack(history).double().numpy()
    return pb
