"""Paper Method I (Section IV.C.1): zero-forcing precoder from the SVD null space of the other users.

For user k let G~_k = [h_1, ..., h_{k-1}, h_{k+1}, ..., h_K]^T (the other users' composite channels, eq.
sys_1aa). With the SVD G~_k = U_k Lambda_k V_k^H the last M - K + 1 right singular vectors v_K, ..., v_M
span its null space (needs M >= K): a beam inside it causes no interference to the other users. The paper
picks any such vector; here the direction inside the null space is the one maximising user k's own gain,
i.e. the projection of conj(h_k) onto the null space, f_k ∝ V_k0 V_k0^H conj(h_k) (V_k0 = null-space basis).
That direction is parallel to column k of the pseudo-inverse ZF precoder, so Method I equals ZF up to the
power allocation, which is either equal per unit-norm stream (p_k = P/K) or water-filling.
"""

from __future__ import annotations

import torch

from ..system import per_sample
from .linear import _require_zf_feasible, water_filling

Tensor = torch.Tensor


def nullspace_directions(h_eff: Tensor) -> Tensor:
    """Unit-norm directions u_k ∝ Proj_null(G~_k) conj(h_k): [B, M, K], h_j^T u_k = 0 for j != k.

    Batched over users: one SVD of the stacked [B, K, K-1, M] other-user matrices.
    """
    _require_zf_feasible(h_eff, "method1")
    B, K, M = h_eff.shape
    target = h_eff.conj()  # [B, K, M]: conj(h_k), the MRT direction of user k
    if K == 1:
        proj = target
    else:
        idx = torch.tensor([[j for j in range(K) if j != k] for k in range(K)], device=h_eff.device)
        others = h_eff[:, idx]  # [B, K, K-1, M]
        _, _, Vh = torch.linalg.svd(others, full_matrices=True)  # Vh [B, K, M, M]
        null = Vh[..., K - 1 :, :]  # rows = conj of v_K..v_M, [B, K, M-K+1, M]
        coeff = (null @ target.unsqueeze(-1))  # V0^H conj(h_k)
        proj = (null.mH @ coeff).squeeze(-1)  # V0 V0^H conj(h_k), [B, K, M]
    unit = proj / proj.norm(dim=-1, keepdim=True).clamp_min(torch.finfo(h_eff.real.dtype).tiny)
    return unit.transpose(-2, -1)


def method1_precoder(h_eff: Tensor, power, noise_power, power_allocation: str = "water_filling") -> Tensor:
    """Method I precoder F [B, M, K], tr(F F^H) = P.

    Args:
        power_allocation: ``"equal"`` (p_k = P/K per unit-norm stream) or ``"water_filling"`` over the
            interference-free streams, SNR per unit power a_k = |h_k^T u_k|^2 / sigma^2.
    """
    U = nullspace_directions(h_eff)
    B, K = h_eff.shape[0], h_eff.shape[1]
    real = h_eff.real.dtype
    P = per_sample(power, h_eff, 0)
    if power_allocation == "equal":
        p = per_sample(power, h_eff) / K * torch.ones(B, K, dtype=real, device=h_eff.device)
    elif power_allocation == "water_filling":
        gains = torch.diagonal(h_eff @ U, dim1=-2, dim2=-1).abs().square() / per_sample(noise_power, h_eff)
        p = water_filling(gains, P)
    else:
        raise ValueError(f"power_allocation: expected 'equal' or 'water_filling', got {power_allocation!r}")
    return U * p.sqrt().to(U.dtype).unsqueeze(-2)
