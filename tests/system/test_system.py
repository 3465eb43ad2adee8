"""ris_thz.system against a per-sample, per-user numpy twin of the paper's formulas (eqs. sys_1, sys_3, sys_6)."""

import numpy as np
import pytest
import torch

from ris_thz.channel import complex_normal, make_generator
from ris_thz.system import (
    cascaded_channel,
    normalize_power,
    phases_from_angles,
    project_unit_modulus,
    sinr,
    sum_rate,
    user_rates,
)

DEVICES = ["cpu", pytest.param("cuda", marks=pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA"))]


def random_system(num_hops, B=3, K=3, M=4, N=(5, 6, 4), dtype=torch.complex128, seed=0, device="cpu"):
    gen = make_generator(seed)

    def cn(*shape):
        return complex_normal((B, *shape), gen, dtype=dtype).to(device)

    sizes = [M, *N[:num_hops]]
    H = [cn(sizes[i + 1], sizes[i]) for i in range(num_hops)]
    g = cn(K, sizes[-1]) if num_hops else torch.zeros(B, K, 0, dtype=dtype, device=device)
    w = cn(K, M)
    phases = [phases_from_angles(2 * np.pi * torch.rand(B, n, generator=gen, dtype=torch.float64)).to(device, dtype)
              for n in sizes[1:]]
    F = cn(M, K)
    noise = torch.rand(B, generator=gen, dtype=torch.float64).to(device) + 0.1
    return H, g, w, phases, F, noise


def twin_rates(H, g, w, phases, F, noise):
    """y_k = (g_k^T Phi_I H_I ... Phi_1 H_1 + w_k) x: explicit diag matrices, one sample and one user at a time."""
    H = [h.cpu().numpy() for h in H]
    g, w, F, noise = g.cpu().numpy(), w.cpu().numpy(), F.cpu().numpy(), noise.cpu().numpy()
    phases = [p.cpu().numpy() for p in phases]
    B, K, M = w.shape
    h_all = np.zeros((B, K, M), dtype=complex)
    rates = np.zeros((B, K))
    for b in range(B):
        for k in range(K):
            row = w[b, k].copy()
            if H:
                prod = H[0][b]
                for i in range(1, len(H)):
                    prod = H[i][b] @ np.diag(phases[i - 1][b]) @ prod
                row = g[b, k] @ np.diag(phases[-1][b]) @ prod + w[b, k]
            h_all[b, k] = row
        for k in range(K):
            signal = abs(h_all[b, k] @ F[b][:, k]) ** 2
            interference = sum(abs(h_all[b, k] @ F[b][:, j]) ** 2 for j in range(K) if j != k)
            rates[b, k] = np.log2(1 + signal / (interference + noise[b]))
    return h_all, rates


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("num_hops", [0, 1, 2, 3])
@pytest.mark.parametrize("users,antennas", [(3, 4), (6, 2)])  # K <= M: user-side product; K > M: BS-side
def test_cascaded_channel_and_rates_match_twin(num_hops, device, users, antennas):
    H, g, w, phases, F, noise = random_system(num_hops, K=users, M=antennas, device=device)
    h = cascaded_channel(H, g, w, phases)
    h_twin, rates_twin = twin_rates(H, g, w, phases, F, noise)
    np.testing.assert_allclose(h.cpu().numpy(), h_twin, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(user_rates(h, F, noise).cpu().numpy(), rates_twin, rtol=1e-10)
    np.testing.assert_allclose(sum_rate(h, F, noise).cpu().numpy(), rates_twin.sum(-1), rtol=1e-10)


def test_sinr_interference_sum_and_scalar_noise():
    h = torch.tensor([[[1.0, 0.0], [0.0, 2.0]]], dtype=torch.complex128)
    F = torch.tensor([[[1.0, 1.0], [1.0, 0.5]]], dtype=torch.complex128)  # columns f_1, f_2
    # user 1: |h1 f1|^2 = 1, |h1 f2|^2 = 1; user 2: |h2 f2|^2 = 1, |h2 f1|^2 = 4
    rho = sinr(h, F, 0.5)
    assert torch.allclose(rho, torch.tensor([[1 / 1.5, 1 / 4.5]], dtype=torch.float64))
    assert torch.allclose(sum_rate(h, F, torch.tensor([0.5])), torch.log2(1 + rho).sum(-1))


def test_single_user_no_interference():
    H, g, w, phases, F, noise = random_system(1, K=1)
    h = cascaded_channel(H, g, w, phases)
    expected = (h @ F).abs().square()[..., 0, 0] / noise
    assert torch.allclose(sinr(h, F, noise)[:, 0], expected)


@pytest.mark.parametrize("dtype", [torch.complex64, torch.complex128])
def test_shapes_dtypes(dtype):
    H, g, w, phases, F, noise = random_system(2, dtype=dtype)
    h = cascaded_channel(H, g, w, phases)
    assert h.shape == (3, 3, 4) and h.dtype == dtype
    rate = sum_rate(h, F, noise.to(h.real.dtype))
    assert rate.shape == (3,) and rate.dtype == h.real.dtype
    assert cascaded_channel([], g, w, []) is w
    with pytest.raises(ValueError, match="phases"):
        cascaded_channel(H, g, w, phases[:1])


def test_normalize_power_and_unit_modulus():
    _, _, _, _, F, _ = random_system(0, K=5, M=6)
    Fn = normalize_power(F, 10.0)
    assert torch.allclose(torch.einsum("bmk,bmk->b", Fn, Fn.conj()).real, torch.full((3,), 10.0, dtype=torch.float64))
    p = torch.tensor([1.0, 2.0, 3.0], dtype=torch.float64)
    assert torch.allclose(normalize_power(F, p).abs().square().sum((-2, -1)), p)
    theta = complex_normal((4, 9), make_generator(1), dtype=torch.complex128)
    theta[0, 0] = 0
    proj = project_unit_modulus(theta)
    assert torch.allclose(proj.abs(), torch.ones(4, 9, dtype=torch.float64))
    assert torch.allclose(proj[1:].angle(), theta[1:].angle())
    assert proj[0, 0] == 1


def test_gradients_flow_through_phases():
    H, g, w, phases, F, noise = random_system(2)
    angles = [torch.zeros(3, p.shape[-1], dtype=torch.float64, requires_grad=True) for p in phases]
    rate = sum_rate(cascaded_channel(H, g, w, [phases_from_angles(a) for a in angles]), F, noise).sum()
    rate.backward()
    assert all(a.grad is not None and a.grad.abs().sum() > 0 for a in angles)


@pytest.mark.parametrize("num_hops", [1, 2, 3])
def test_hop_factors_make_the_channel_linear_in_each_hops_phases(num_hops):
    from ris_thz.system import hop_factors

    H, g, w, phases, F, noise = random_system(num_hops)
    h = cascaded_channel(H, g, w, phases)
    for hop in range(num_hops):
        R, L = hop_factors(H, g, phases, hop)
        assert torch.allclose((L * phases[hop].unsqueeze(-2)) @ R + w, h, atol=1e-12)
