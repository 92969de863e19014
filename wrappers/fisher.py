"""Fisher Denoising Sensitivity (FDS) and the Fisher normal.

For one reverse step with fixed ``(a_t, t)`` the paper's Step-FDS is

    I_t(a_t; C) = (1 - abar_t) / abar_t * || d eps(C, a_t, t) / d C ||_F^2 .

Rows of a batch are independent samples (each has its own copy of C), so one
vector-Jacobian product over the whole batch gives every row's own product.

* :func:`hutchinson_sq_norm`: ``E_v ||J^T v||^2`` with Rademacher probes ``v``.
* :func:`exact_sq_norm`: the full Jacobian, one VJP per output coordinate
  (for small models, tests and diagnostics).
* :func:`fisher_normal`: ``g_t = grad_a I_t`` by double back-propagation.
* :func:`ops_normal`: FPG-OPS' proxy ``q = W W^T eps`` per time step.
"""

from __future__ import annotations

from collections.abc import Callable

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
