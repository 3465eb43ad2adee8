"""Array geometry, placements, user drops and the spherical/planar link geometry."""

import dataclasses
import math

import pytest
import torch

from ris_thz.channel import (
    ScenarioConfig,
    draw_user_positions,
    link_geometry,
    make_generator,
    ris_shape,
    scenario_layout,
    ula_positions,
    upa_positions,
    wavelength,
)


def test_ris_shape():
    assert ris_shape(64) == (8, 8)
    assert ris_shape(128) == (8, 16)
    assert ris_shape(7) == (1, 7)
    assert ris_shape(128, 4) == (4, 32)
    with pytest.raises(ValueError, match="ris_rows"):
        ris_shape(128, 6)
    with pytest.raises(ValueError, match="ris_elements"):
        ris_shape(0)


def test_array_spacing_and_orientation():
    lam = wavelength(120e9)
    normal = torch.tensor([0.6, -0.8, 0.0], dtype=torch.float64)
    centre = torch.tensor([1.0, 2.0, 0.0], dtype=torch.float64)
    upa = upa_positions(8, 16, 2 * lam, centre, normal)
    assert upa.shape == (128, 3)
    assert torch.allclose(upa.mean(0), centre)
    assert torch.allclose((upa - centre) @ normal, torch.zeros(128, dtype=torch.float64), atol=1e-15)  # planar
    grid = upa.reshape(8, 16, 3)
    assert torch.allclose((grid[:, 1:] - grid[:, :-1]).norm(dim=-1), torch.tensor(2 * lam, dtype=torch.float64))
    assert torch.allclose((grid[1:] - grid[:-1])[..., 2], torch.tensor(2 * lam, dtype=torch.float64))  # rows along z
    ula = ula_positions(8, 2 * lam, torch.zeros(3, dtype=torch.float64), torch.tensor([0.0, 1.0, 0.0]).double())
    assert torch.allclose(ula[1:, 1] - ula[:-1, 1], torch.tensor(2 * lam, dtype=torch.float64))


def test_chain_layout_faces_neighbours():
    cfg = ScenarioConfig(num_hops=3, distance_m=12.0, ris_offset_m=2.0)
    layout = scenario_layout(cfg)
    c, n = layout.ris_centres, layout.ris_normals
    assert torch.allclose(c[:, 0], torch.tensor([3.0, 6.0, 9.0], dtype=torch.float64))
    assert torch.allclose(c[:, 1], torch.tensor([2.0, -2.0, 2.0], dtype=torch.float64))
    assert torch.allclose(n.norm(dim=-1), torch.ones(3, dtype=torch.float64))
    nodes = torch.cat([layout.bs_position[None], c, layout.user_centre[None]])
    for i in range(3):  # bisector: previous and next node at the same angle, both in front
        to_prev = (nodes[i] - c[i]) / (nodes[i] - c[i]).norm()
        to_next = (nodes[i + 2] - c[i]) / (nodes[i + 2] - c[i]).norm()
        assert float(to_prev @ n[i]) == pytest.approx(float(to_next @ n[i]))
        assert float(to_prev @ n[i]) > 0.3
    prev = scenario_layout(ScenarioConfig(num_hops=2, ris_facing="previous"))
    to_bs = -prev.ris_centres[0] / prev.ris_centres[0].norm()
    assert torch.allclose(prev.ris_normals[0], to_bs)


def test_random_disk_layout_seeded():
    cfg = ScenarioConfig(num_hops=6, placement="random_disk", disk_diameter_m=100.0, distance_m=10.0, layout_seed=3)
    a, b = scenario_layout(cfg), scenario_layout(cfg)
    assert torch.equal(a.ris_centres, b.ris_centres)
    other = scenario_layout(ScenarioConfig(**{**cfg.__dict__, "layout_seed": 4}))
    assert not torch.equal(a.ris_centres, other.ris_centres)
    mid = a.user_centre / 2
    assert bool(((a.ris_centres - mid).norm(dim=-1) <= 50.0).all())
    assert bool((a.ris_centres[1:, 0] >= a.ris_centres[:-1, 0]).all())  # ordered along the BS -> user axis


def test_user_drop():
    cfg = ScenarioConfig(users=16, user_spread_m=1.5, distance_m=7.0)
    layout = scenario_layout(cfg)
    pos = draw_user_positions(cfg, layout, 200, make_generator(1))
    assert pos.shape == (200, 16, 3) and pos.dtype == torch.float64
    r = (pos - layout.user_centre).norm(dim=-1)
    assert float(r.max()) <= 1.5 and float(r.mean()) == pytest.approx(1.0, rel=0.05)  # E r = 2R/3
    assert not torch.equal(pos[0], pos[1])
    shared = draw_user_positions(ScenarioConfig(user_positions="per_batch"), layout, 5, make_generator(1))
    assert torch.equal(shared[0], shared[4])
    again = draw_user_positions(cfg, layout, 200, make_generator(1))
    assert torch.equal(pos, again)


def test_cell_layout_places_every_user_on_its_own_uniformly_over_the_cell():
    cfg = ScenarioConfig(users=8, user_spread_m=1.5, distance_m=7.0, user_layout="cell", cell_min_m=2.0,
                         cell_max_m=20.0)
    layout = scenario_layout(cfg)
    pos = draw_user_positions(cfg, layout, 2000, make_generator(3))
    x, y = pos[..., 0].flatten(), pos[..., 1].flatten()
    assert float(x.min()) >= 2.0 and float(x.max()) <= 20.0 and float(y.abs().max()) <= 1.5
    assert torch.all(pos[..., 2] == 0)
    # uniform in x and in y: the empirical CDF within a Kolmogorov-Smirnov band of the uniform one
    for v, lo, hi in ((x, 2.0, 20.0), (y, -1.5, 1.5)):
        emp = torch.sort(v).values
        ref = (emp - lo) / (hi - lo)
        ks = float((torch.arange(1, emp.numel() + 1, dtype=torch.float64) / emp.numel() - ref).abs().max())
        assert ks < 1.63 / math.sqrt(emp.numel())  # 1 % level
    # independent users: the spread of distances inside one realisation is the cell's, not a cluster's
    within = pos[..., 0].std(dim=-1).mean()
    assert float(within) == pytest.approx(18.0 / math.sqrt(12), rel=0.1)
    # the same two draws per user as the cluster layout, so a seed gives the same stream either way
    cluster = draw_user_positions(dataclasses.replace(cfg, user_layout="cluster"), layout, 2000, make_generator(3))
    u0 = (pos[..., 0] - 2.0) / 18.0
    r = (cluster - layout.user_centre).norm(dim=-1)
    torch.testing.assert_close(r, 1.5 * u0.sqrt())
    # and the channels follow: a cell user at 18 m has a weaker direct link than one at 3 m
    from ris_thz.channel import sample_channels
    ch = sample_channels(dataclasses.replace(cfg, num_hops=0, rician_k_w=float("inf"), users=2), 64,
                         generator=make_generator(5))
    d = draw_user_positions(dataclasses.replace(cfg, users=2), layout, 64, make_generator(5))[..., 0]
    gain = ch.w.abs().pow(2).sum(-1)
    near, far = d < 5, d > 15
    assert near.any() and far.any() and float(gain[near].min()) > float(gain[far].max())


@pytest.mark.parametrize("override, message", [
    (dict(user_layout="ring"), "user_layout: unknown value 'ring'"),
    (dict(user_layout="cell", cell_min_m=0.0), "cell_min_m: must be a finite number > 0"),
    (dict(user_layout="cell", cell_min_m=5.0, cell_max_m=4.0), "cell_max_m: must be a finite number >= cell_min_m"),
])
def test_cell_layout_keys_are_checked(override, message):
    from ris_thz.channel import validate_scenario
    with pytest.raises(ValueError, match=message):
        validate_scenario(ScenarioConfig(**override))


def test_spherical_distances_exact_and_planar_far_field():
    lam = wavelength(120e9)
    normal = torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64)
    ris = upa_positions(8, 16, 2 * lam, torch.zeros(3, dtype=torch.float64), normal)
    tx = ula_positions(8, 2 * lam, torch.tensor([3.0, 4.0, 0.0], dtype=torch.float64),
                       torch.tensor([0.0, 1.0, 0.0], dtype=torch.float64))
    geom = link_geometry(tx, ris, rx_normal=normal)
    brute = (ris[:, None, :] - tx[None, :, :]).norm(dim=-1)  # [R, T]
    assert torch.allclose(geom.phase_distance, brute, atol=1e-12, rtol=0)
    brute_cos = ((tx[None] - ris[:, None]) @ normal) / brute
    assert torch.allclose(geom.cos_rx, brute_cos, atol=1e-12)
    # far field (200 m >> 2 D^2 / lambda): planar phases agree with the exact ones to << 1 rad
    far = tx + tx.mean(0) * 39  # same array, 200 m away
    exact = link_geometry(far, ris, wavefront="spherical").phase_distance
    planar = link_geometry(far, ris, wavefront="planar").phase_distance
    err = (2 * math.pi / lam * (exact - planar)).abs().max()
    assert float(err) < 0.05
    # ... but at 1 m the planar approximation is off by radians (near field of the RIS)
    near = tx - tx.mean(0) * 0.8  # 1 m away
    err_near = (2 * math.pi / lam * (link_geometry(near, ris).phase_distance
                                      - link_geometry(near, ris, wavefront="planar").phase_distance)).abs().max()
    assert float(err_near) > 1.0
    with pytest.raises(ValueError, match="wavefront"):
        link_geometry(tx, ris, wavefront="cylindrical")
