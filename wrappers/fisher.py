"""Fisher Denoising Sensitivity (FDS) and the Fisher normal.

For one reverse step with fixed ``(a_t, t)`` the paper's Step-FDS is

    I_t(a_t; C) = (1 - abar_t) / abar_t * || d eps(C, a_t, t) / d C ||_F^2 .

Rows of a batch are independent samples (each has its own copy of C), so one
vector-Jacobian product over the whole batch gives every row's own product.

* :func:`fisher_estimate`: the sampler's workhorse. ``I_t`` and the Fisher normal
  ``g_t = grad_a I_t`` with every probe of the estimate stacked along the batch (one forward and
  one backward per chunk of probes): exact (all D output directions of ``d eps / dC``) or
  Hutchinson probes; the second derivative by double back-propagation or by a central finite
  difference of the condition-side VJP (no double backward). A Fisher term that does not depend
  on the actions gives a zero normal, never an autograd error.
* :func:`subspace_probes` / :func:`track_subspace`: the ``'subspace'`` estimator's probes, a
  dominant subspace of ``d eps / dC`` tracked across reverse steps (one block power iteration
  per step, from products the finite-difference scheme computes anyway) plus orthogonal
  residual probes.
* :func:`hutchinson_sq_norm`, :func:`exact_sq_norm`, :func:`exact_jacobian`, :func:`step_fds`,
  :func:`fisher_normal`, :func:`fisher_normal_fd`: the one-probe-at-a-time reference versions
  (analysis and tests).
* :func:`ops_normal`: FPG-OPS' proxy ``q = W W^T eps`` per time step.

See docs/fisher_normal.md for the accuracy and cost of each estimator.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch


def fds_coefficient(alpha_bar: torch.Tensor | float) -> torch.Tensor:
    """``(1 - abar_t) / abar_t``, the factor from ``d a0_hat / d C = -sqrt((1-abar)/abar) d eps/dC``."""
    alpha_bar = torch.as_tensor(alpha_bar, dtype=torch.float64)
    return (1.0 - alpha_bar) / alpha_bar


def rademacher(shape: torch.Size | tuple[int, ...], generator: torch.Generator | None,
               dtype: torch.dtype, device: torch.device | str = "cpu") -> torch.Tensor:
    """Random signs +-1 (Hutchinson probes)."""
    bits = torch.randint(0, 2, tuple(shape), generator=generator, device=device)
    return (bits * 2 - 1).to(dtype)


def hutchinson_sq_norm(
    output: torch.Tensor,
    inputs: torch.Tensor,
    num_probes: int = 1,
    generator: torch.Generator | None = None,
    create_graph: bool = False,
    probes: torch.Tensor | None = None,
    retain_graph: bool = False,
) -> torch.Tensor:
    """Per-row Hutchinson estimate of ``||d output / d inputs||_F^2``.

    ``output`` is ``(B, ...)`` and depends on ``inputs`` ``(B, ...)`` row by row.
    ``probes`` (``(P, *output.shape)``) overrides the random Rademacher probes.
    Returns ``(B,)``. Each probe costs one backward pass.
    """
    if probes is None:
        probes = torch.stack(
            [rademacher(output.shape, generator, output.dtype, output.device) for _ in range(num_probes)]
        )
    total = output.new_zeros(output.shape[0])
    for p, v in enumerate(probes):
        (vjp,) = torch.autograd.grad(
            output, inputs, v, retain_graph=retain_graph or create_graph or p < len(probes) - 1,
            create_graph=create_graph,
        )
        total = total + vjp.flatten(1).pow(2).sum(1)
    return total / len(probes)


def exact_sq_norm(output: torch.Tensor, inputs: torch.Tensor, create_graph: bool = False) -> torch.Tensor:
    """Per-row exact ``||d output / d inputs||_F^2`` (one VJP per output coordinate)."""
    batch = output.shape[0]
    flat = output.reshape(batch, -1)
    dim = flat.shape[1]
    total = output.new_zeros(batch)
    for d in range(dim):
        basis = torch.zeros_like(flat)
        basis[:, d] = 1.0
        (vjp,) = torch.autograd.grad(
            flat, inputs, basis, retain_graph=True, create_graph=create_graph
        )
        total = total + vjp.flatten(1).pow(2).sum(1)
    return total


def exact_jacobian(output: torch.Tensor, inputs: torch.Tensor) -> torch.Tensor:
    """Per-row Jacobian ``(B, prod(output.shape[1:]), prod(inputs.shape[1:]))``."""
    batch = output.shape[0]
    flat = output.reshape(batch, -1)
    rows = []
    for d in range(flat.shape[1]):
        basis = torch.zeros_like(flat)
        basis[:, d] = 1.0
        (vjp,) = torch.autograd.grad(flat, inputs, basis, retain_graph=True)
        rows.append(vjp.reshape(batch, -1))
    return torch.stack(rows, dim=1)


def step_fds(
    eps_fn: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    noisy_actions: torch.Tensor,
    cond: torch.Tensor,
    alpha_bar: float | torch.Tensor,
    estimator: str = "exact",
    num_probes: int = 1,
    generator: torch.Generator | None = None,
    probes: torch.Tensor | None = None,
) -> torch.Tensor:
    """Step-FDS ``I_t`` per row, for analysis (no graph kept). ``eps_fn(a, cond) -> eps``."""
    with torch.enable_grad():
        cond = cond.detach().requires_grad_(True)
        eps = eps_fn(noisy_actions.detach(), cond)
        if estimator == "exact":
            sq = exact_sq_norm(eps, cond)
        elif estimator == "hutchinson":
            sq = hutchinson_sq_norm(eps, cond, num_probes, generator, probes=probes)
        else:
            raise ValueError(f"estimator must be 'exact' or 'hutchinson', got {estimator!r}")
    return (fds_coefficient(alpha_bar).to(sq.dtype) * sq).detach()


def fisher_normal(
    eps_fn: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    noisy_actions: torch.Tensor,
    cond: torch.Tensor,
    alpha_bar: float | torch.Tensor,
    estimator: str = "exact",
    num_probes: int = 1,
    generator: torch.Generator | None = None,
    probes: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """``(I_t, g_t = grad_a I_t)`` per row, by double back-propagation."""
    with torch.enable_grad():
        actions = noisy_actions.detach().requires_grad_(True)
        cond = cond.detach().requires_grad_(True)
        eps = eps_fn(actions, cond)
        if estimator == "exact":
            sq = exact_sq_norm(eps, cond, create_graph=True)
        elif estimator == "hutchinson":
            sq = hutchinson_sq_norm(eps, cond, num_probes, generator, create_graph=True, probes=probes)
        else:
            raise ValueError(f"estimator must be 'exact' or 'hutchinson', got {estimator!r}")
        fds = fds_coefficient(alpha_bar).to(sq.dtype) * sq
        (normal,) = torch.autograd.grad(fds.sum(), actions)
    return fds.detach(), normal.detach()


def ops_normal(eps: torch.Tensor, head_weight: torch.Tensor) -> torch.Tensor:
    """FPG-OPS' Fisher-normal proxy in action space, ``q = W W^T eps`` per time step.

    ``eps`` is ``(B, H, A)``, ``head_weight`` ``W_c`` is ``(A, C_h)``. ``W^T eps`` equals
    ``g_h = d(0.5 ||eps||^2) / d h`` for the 1x1 head, so no backward pass is needed.
    """
    gram = head_weight @ head_weight.T  # (A, A) = W_c W_c^T
    return eps @ gram.T.to(eps.dtype)


def ops_lift(vector: torch.Tensor, head_weight: torch.Tensor) -> torch.Tensor:
    """``W W^T vector`` per time step (maps an action-space vector into the head's span)."""
    return ops_normal(vector, head_weight)


def remove_component(vector: torch.Tensor, normal: torch.Tensor, eps: float = 1e-30) -> torch.Tensor:
    """``vector - (vector . normal / |normal|^2) normal`` per row (rows with a zero normal unchanged)."""
    flat_v = vector.reshape(vector.shape[0], -1)
    flat_n = normal.reshape(normal.shape[0], -1)
    nn_ = flat_n.pow(2).sum(1)
    coef = torch.where(nn_ > eps, (flat_v * flat_n).sum(1) / nn_.clamp_min(eps), torch.zeros_like(nn_))
    return (flat_v - coef[:, None] * flat_n).reshape(vector.shape)


def row_cosine(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """Cosine similarity per row of two ``(B, ...)`` tensors (0 where either is zero)."""
    fx, fy = x.reshape(x.shape[0], -1), y.reshape(y.shape[0], -1)
    denom = fx.norm(dim=1) * fy.norm(dim=1)
    return torch.where(denom > 0, (fx * fy).sum(1) / denom.clamp_min(1e-30), torch.zeros_like(denom))


def fisher_normal_fd(
    eps_fn: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    noisy_actions: torch.Tensor,
    cond: torch.Tensor,
    alpha_bar: float | torch.Tensor,
    probes: torch.Tensor,
    fd_step: float = 1e-3,
    eps: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """``(I_t, g_t)`` with the Fisher normal by a finite difference, no double backward.

    For a Hutchinson probe ``v`` and ``w = J_C^T v`` (one VJP),
    ``grad_a ||J_C^T v||^2 = 2 grad_a [v . (J_C w)]`` with ``w`` held fixed, and
    ``J_C w`` is the derivative of ``eps`` along ``w`` in condition space, taken as the
    central difference ``(eps(C + h w) - eps(C - h w)) / 2h``. Cost per probe: one VJP,
    two forwards and one first-order backward to the actions. Per row
    ``h = fd_step * (1 + |C|) / |w|``. ``probes`` is ``(P, *eps.shape)``. Pass ``eps``
    (computed from ``cond``, a leaf requiring grad) to reuse a forward pass already done.
    """
    coef = fds_coefficient(alpha_bar)
    with torch.enable_grad():
        c = cond
        if eps is None:
            c = cond.detach().requires_grad_(True)
            eps = eps_fn(noisy_actions.detach(), c)
        ws = []
        for p, v in enumerate(probes):
            (w,) = torch.autograd.grad(eps, c, v, retain_graph=p < len(probes) - 1)
            ws.append(w)
        actions = noisy_actions.detach().requires_grad_(True)
        normal = torch.zeros_like(actions)
        sq = torch.zeros(cond.shape[0], dtype=eps.dtype)
        c_norm = cond.detach().flatten(1).norm(dim=1)
        for v, w in zip(probes, ws, strict=True):
            w_norm = w.flatten(1).norm(dim=1)
            sq = sq + w_norm.pow(2)
            h = fd_step * (1 + c_norm) / w_norm.clamp_min(1e-30)
            shift = h.reshape(-1, *([1] * (cond.ndim - 1))) * w
            plus = eps_fn(actions, cond.detach() + shift)
            minus = eps_fn(actions, cond.detach() - shift)
            directional = ((plus - minus) * v).flatten(1).sum(1) / (2 * h)
            (grad,) = torch.autograd.grad(directional.sum(), actions)
            normal = normal + grad
    k = len(probes)
    return (coef.to(sq.dtype) * sq / k).detach(), (2 * coef.to(normal.dtype) * normal / k).detach()


# ---------------------------------------------------------------------------------------------------------------
# Batched estimators: every probe of one estimate in one stacked forward/backward pass.
# ---------------------------------------------------------------------------------------------------------------

Predict = Callable[[torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor]


@dataclass
class FisherEstimate:
    """Step-FDS and (optionally) the Fisher normal of one batched evaluation.

    ``fds`` is ``(N,)``; ``normal`` is ``(N, H, A)`` or None; ``network_passes`` counts the
    stacked backward passes through the network (a stacked pass over P probes counts once);
    ``zero_normal`` is ``(N,)`` bool: rows whose Fisher term does not depend on the actions.
    """

    fds: torch.Tensor
    normal: torch.Tensor | None
    network_passes: int
    zero_normal: torch.Tensor | None = None
    jjt: torch.Tensor | None = None


def basis_probes(shape: tuple[int, ...], dtype: torch.dtype, device: torch.device | str = "cpu") -> torch.Tensor:
    """The ``D = prod(shape[1:])`` unit output directions, ``(D, *shape)``: ``sum_d ||J^T e_d||^2 = ||J||_F^2``."""
    rows, dim = shape[0], math.prod(shape[1:])
    eye = torch.eye(dim, dtype=dtype, device=device)
    return eye[:, None, :].expand(dim, rows, dim).reshape(dim, *shape).contiguous()


def _stack(x: torch.Tensor, copies: int) -> torch.Tensor:
    """``copies`` copies of a ``(N, ...)`` tensor along the batch: row ``p * N + n`` is ``x[n]``."""
    return x.repeat(copies, *([1] * (x.ndim - 1)))


def _row_sq(x: torch.Tensor) -> torch.Tensor:
    return x.flatten(1).pow(2).sum(1)


def fisher_estimate(
    predict: Predict,
    actions: torch.Tensor,
    timesteps: torch.Tensor,
    cond: torch.Tensor,
    alpha_bar: float | torch.Tensor,
    probes: torch.Tensor | str,
    *,
    with_normal: bool = True,
    scheme: str = "autograd",
    chunk: int = 16,
    fd_step: float = 1e-3,
    reduction: str = "mean",
    return_jjt: bool = False,
) -> FisherEstimate:
    """Step-FDS ``I_t`` and the Fisher normal ``g_t = grad_a I_t`` with all probes batched.

    ``predict(a, t, c) -> eps`` is the noise predictor (e.g. ``policy.predict_eps``); ``actions``
    ``(N, H, A)``, ``timesteps`` ``(N,)``, ``cond`` ``(N, ...)``. ``probes`` is ``(P, N, H, A)`` (Hutchinson:
    ``I = coef / P * sum_p ||J_C^T v_p||^2``) or ``'exact'`` (the D unit output directions,
    ``I = coef * ||J_C||_F^2``, the exact value and the exact normal).

    The probes are processed ``chunk`` at a time; each chunk stacks its probes along the batch
    dimension (``chunk * N`` rows), so one forward and one backward pass give every probe's
    vector-Jacobian product ``J_C^T v``. The normal is then

    * ``scheme='autograd'``: one double backward of ``sum_p ||J_C^T v_p||^2`` to the actions
      (the paper's "VJP-Fisher", batched);
    * ``scheme='fd'``: no double backward: with ``w_p = J_C^T v_p`` held fixed,
      ``grad_a ||J_C^T v_p||^2 = 2 grad_a [v_p . J_C w_p]`` and ``J_C w_p`` is the central difference
      ``(eps(C + h w_p) - eps(C - h w_p)) / 2h``; one more stacked forward and a first-order backward.

    With the same probes both schemes estimate the same normal (``fd`` up to ``O(h^2)``).
    A Fisher term that does not depend on the actions (or on C) gives a zero normal (flagged in
    ``zero_normal``), never an autograd error.
    """
    if scheme not in ("autograd", "fd"):
        raise ValueError(f"scheme must be 'autograd' or 'fd', got {scheme!r}")
    if not isinstance(chunk, int) or chunk < 1:
        raise ValueError(f"chunk must be a positive int, got {chunk!r}")
    n = actions.shape[0]
    coef = fds_coefficient(alpha_bar)
    if isinstance(probes, str):
        if probes != "exact":
            raise ValueError(f"probes must be a (P, N, H, A) tensor or 'exact', got {probes!r}")
        probes = basis_probes(tuple(actions.shape), actions.dtype, actions.device)
        scale = 1.0
    else:
        if probes.ndim != actions.ndim + 1 or tuple(probes.shape[1:]) != tuple(actions.shape):
            raise ValueError(f"probes must be (P, {', '.join(map(str, actions.shape))}), got {tuple(probes.shape)}")
        if reduction not in ("mean", "sum"):
            raise ValueError(f"reduction must be 'mean' or 'sum', got {reduction!r}")
        scale = 1.0 / probes.shape[0] if reduction == "mean" else 1.0
    if return_jjt and not (with_normal and scheme == "fd"):
        raise ValueError("return_jjt needs with_normal=True and scheme='fd'")
    sq = actions.new_zeros(n)
    normal = torch.zeros_like(actions) if with_normal else None
    passes = 0
    jjt_blocks: list[torch.Tensor] = []
    with torch.enable_grad():
        a_leaf = actions.detach().requires_grad_(with_normal)
        for first in range(0, probes.shape[0], chunk):
            block = probes[first : first + chunk]
            copies = block.shape[0]
            v = block.reshape(copies * n, *actions.shape[1:]).to(actions.dtype)
            t_rep = _stack(timesteps, copies)
            c_rep = _stack(cond.detach(), copies).requires_grad_(True)
            graph = with_normal and scheme == "autograd"
            a_rep = _stack(a_leaf, copies) if graph else _stack(actions.detach(), copies)
            eps = predict(a_rep, t_rep, c_rep)
            (w,) = torch.autograd.grad(eps, c_rep, v, create_graph=graph, allow_unused=True)
            passes += 1
            if w is None:  # eps does not depend on C: I = 0 and so is its gradient
                if return_jjt:
                    jjt_blocks.append(torch.zeros_like(block))
                continue
            block_sq = _row_sq(w).reshape(copies, n)
            sq = sq + block_sq.detach().sum(0)
            if not with_normal:
                continue
            if scheme == "autograd":
                if not block_sq.requires_grad:  # ||J_C|| does not depend on the actions
                    continue
                (grad,) = torch.autograd.grad(block_sq.sum(), a_leaf, allow_unused=True)
            else:
                w = w.detach()
                c0 = cond.detach().flatten(1).norm(dim=1)
                w_norm = w.flatten(1).norm(dim=1).reshape(copies, n)
                h = (fd_step * (1 + c0)[None] / w_norm.clamp_min(1e-30)).reshape(-1)
                shift = h.reshape(-1, *([1] * (cond.ndim - 1))).to(w.dtype) * w
                a2 = _stack(_stack(a_leaf, copies), 2)
                c2 = torch.cat([c_rep.detach() + shift, c_rep.detach() - shift])
                out = predict(a2, _stack(t_rep, 2), c2)
                plus, minus = out[: copies * n], out[copies * n :]
                along = (plus - minus) / (2 * h.to(out.dtype)).reshape(-1, *([1] * (out.ndim - 1)))  # J_C w
                if return_jjt:
                    jjt_blocks.append(along.detach().reshape(block.shape))
                directional = (along * v).flatten(1).sum(1)
                if not directional.requires_grad:
                    continue
                (grad,) = torch.autograd.grad(2 * directional.sum(), a_leaf, allow_unused=True)
            passes += 1
            if grad is not None:
                normal = normal + grad.detach()
    coef = coef.to(sq.dtype)
    zero = None
    if with_normal:
        normal = (coef * scale * normal).detach()
        zero = _row_sq(normal) == 0
    jjt = torch.cat(jjt_blocks) if return_jjt else None
    return FisherEstimate((coef * scale * sq).detach(), normal, passes, zero, jjt)


def subspace_probes(shape, total: int, rank: int, basis: torch.Tensor | None,
                    draw: Callable[[tuple[int, ...]], torch.Tensor]) -> tuple[torch.Tensor | str, int]:
    """Probes of the ``'subspace'`` estimator: ``(probes (P, N, H, A), tracked rank used)``.

    The tracked orthonormal directions ``basis`` ``(N, D, r)`` enter with weight 1; the
    ``total - r`` residual probes are a random orthonormal set of the complement scaled by
    ``sqrt((D - r) / (total - r))``, so ``sum_p ||J^T v_p||^2`` is unbiased for ``||J||_F^2`` and
    exact when ``total >= D`` (then ``'exact'`` is returned). Without a basis yet (first step)
    every probe is residual. ``draw(shape)`` returns standard normal draws of that shape.
    """
    n, dim = shape[0], math.prod(shape[1:])
    if total >= dim:
        return "exact", 0
    used = 0 if basis is None else min(rank, basis.shape[2])
    residual = total - used
    gauss = draw((n, dim, residual))
    dtype = gauss.dtype
    if used:
        q = basis[:, :, :used].to(dtype)
        gauss = gauss - q @ (q.transpose(1, 2) @ gauss)
    z, _ = torch.linalg.qr(gauss)
    z = z * math.sqrt((dim - used) / residual)
    vecs = z if not used else torch.cat([basis[:, :, :used].to(dtype), z], dim=2)  # (N, D, P)
    return vecs.permute(2, 0, 1).reshape(total, *shape).contiguous(), used


def track_subspace(jjt: torch.Tensor, rank: int) -> torch.Tensor:
    """One block power-iteration step: the top ``rank`` left singular vectors of ``J J^T V`` per row.

    ``jjt`` is ``(P, N, H, A)``, the products ``J J^T v_p`` that the finite-difference scheme computes
    anyway (:attr:`FisherEstimate.jjt`); returns ``(N, D, rank)`` orthonormal columns.
    """
    total, n = jjt.shape[0], jjt.shape[1]
    y = jjt.reshape(total, n, -1).permute(1, 2, 0)  # (N, D, P)
    u, _, _ = torch.linalg.svd(y.to(torch.float64), full_matrices=False)
    return u[:, :, :rank].to(jjt.dtype)
