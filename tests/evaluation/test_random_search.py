"""The evaluation library: random search (``solve("random", tries=T)``) and the best-action tracker, the two
references every learner's number is read against."""

from __future__ import annotations

from pathlib import Path

import torch
from tensordict import TensorDict

from ris_thz.beamforming import solve
from ris_thz.beamforming.linear import closed_form_precoder
from ris_thz.channel import make_generator, sample_channels
from ris_thz.channel.config import ScenarioConfig
from ris_thz.evaluation import BestTracker, heldout_channels, heldout_seed
from ris_thz.system import cascaded_channel, random_phases, sum_rate


def _channels(B=6, K=3, M=4, N=8, hops=1):
    cfg = ScenarioConfig(kind="iid", num_hops=hops, users=K, antennas=M, ris_elements=N, snr_db=20.0)
    return sample_channels(cfg, B, generator=make_generator(3))


def test_random_search_is_the_best_of_its_draws_brute_force():
    ch = _channels()
    T = 5
    res = solve("random", ch, power=1.0, generator=make_generator(11), tries=T)
    # brute-force twin: the same draws (B * T phases from the same generator, draw j of channel b at b * T + j),
    # each scored on the original channels one by one
    thetas = random_phases(ch.batch_size * T, ch.ris_elements, generator=make_generator(11), dtype=ch.dtype)
    best = torch.full((ch.batch_size,), -float("inf"), dtype=torch.float64)
    for b in range(ch.batch_size):
        for j in range(T):
            th = [t[b * T + j: b * T + j + 1] for t in thetas]
            h = cascaded_channel([H[b:b + 1] for H in ch.H], ch.g[b:b + 1], ch.w[b:b + 1], th)
            F = closed_form_precoder(h, 1.0, ch.noise_tensor()[b:b + 1])
            best[b] = max(best[b], float(sum_rate(h, F, ch.noise_tensor()[b:b + 1])))
    torch.testing.assert_close(res.sum_rate.double(), best, rtol=1e-4, atol=1e-4)
    # the returned action achieves the reported rate, and it is feasible
    assert torch.allclose(res.phases[0].abs(), torch.ones(1), atol=1e-5)
    h = cascaded_channel(ch.H, ch.g, ch.w, res.phases)
    torch.testing.assert_close(sum_rate(h, res.F, ch.noise_tensor()), res.sum_rate, rtol=1e-5, atol=1e-5)


def test_random_search_never_gets_worse_with_more_tries():
    ch = _channels()
    few = solve("random", ch, power=1.0, generator=make_generator(5), tries=4, chunk=4).sum_rate
    many = solve("random", ch, power=1.0, generator=make_generator(5), tries=12, chunk=4).sum_rate
    assert bool((many >= few).all()) and bool((many > few).any())  # first chunk identical, then only better
    one = solve("random", ch, power=1.0, generator=make_generator(5)).sum_rate
    assert float(many.mean()) > float(one.mean())


def _step(rate, F, theta):
    prev = TensorDict({"F": torch.view_as_real(F), "theta_1": torch.view_as_real(theta)}, batch_size=[rate.shape[0]])
    return TensorDict({"sum_rate": rate, "prev_action": prev}, batch_size=[rate.shape[0]])


def test_best_tracker_keeps_the_best_action_per_env():
    B, M, K, N = 3, 2, 2, 4
    gen = torch.Generator().manual_seed(0)
    actions = [(torch.randn(B, M, K, generator=gen, dtype=torch.complex64),
                torch.randn(B, N, generator=gen, dtype=torch.complex64)) for _ in range(3)]
    rates = torch.tensor([[1.0, 5.0, 2.0], [3.0, 5.0, 1.0], [2.0, 4.0, 2.0]])
    tracker = BestTracker.empty(B, "cpu")
    for r, (F, th) in zip(rates, actions):
        tracker.update(_step(r, F, th))
    assert tracker.sum_rate.tolist() == [3.0, 5.0, 2.0]
    # env 0: step 1 wins; env 1: step 0 (a tie later does not replace it); env 2: step 0 (tie at step 2)
    for b, step in enumerate([1, 0, 0]):
        torch.testing.assert_close(tracker.F[b], actions[step][0][b])
        torch.testing.assert_close(tracker.phases[0][b], actions[step][1][b])
    again = BestTracker.from_state(tracker.state_dict())
    assert again.sum_rate.tolist() == tracker.sum_rate.tolist()


def test_heldout_set_is_seeded_and_distinct_from_other_seeds():
    cfg = ScenarioConfig(kind="iid", num_hops=1, users=2, antennas=2, ris_elements=4)
    a, b = heldout_channels(cfg, 4, 7, "cpu"), heldout_channels(cfg, 4, 7, "cpu")
    c = heldout_channels(cfg, 4, 8, "cpu")
    assert torch.equal(a.g, b.g) and not torch.equal(a.g, c.g)

    class Budget:
        eval_seed_offset = 10_000

    class Cfg:
        seed, budget = 3, Budget()

    assert heldout_seed(Cfg()) == 10_003


def test_refinement_starts_from_the_policy_phases_and_from_one_random_start():
    from ris_thz.evaluation.summary import refinement

    ch = _channels(B=5, K=2, M=4, N=8, hops=1)
    good = solve("ao", ch, power=1.0, generator=make_generator(1), restarts=4, max_iters=60)
    out = refinement(ch, good.phases, solver="ao", iters=5, power=1.0, seed=21)
    assert out["solver"] == "ao" and out["iterations"] == 5
    # AO is monotone from its start: 5 iterations from AO's own optimum cannot fall below it
    assert out["policy_start"]["mean_sum_rate"] >= float(good.sum_rate.double().mean()) - 1e-4
    # the random start is one seeded AO start with the same iteration budget (twin call)
    twin = solve("ao", ch, power=1.0, generator=make_generator(21), phase_init="random", restarts=1, max_iters=5)
    assert abs(out["random_start"]["mean_sum_rate"] - float(twin.sum_rate.double().mean())) < 1e-6
    # zero iterations return the start itself: theta = 1 gives the closed-form precoder's rate
    ones = [torch.ones_like(p) for p in good.phases]
    still = refinement(ch, ones, solver="rcg", iters=0, power=1.0, seed=0)
    theta1 = solve("zf_wf", ch, power=1.0, phase_init="ones")
    assert abs(still["policy_start"]["mean_sum_rate"] - float(theta1.sum_rate.double().mean())) < 1e-4


def test_policy_summary_reports_the_refined_policy_beside_full_ao():
    from ris_thz.evaluation.summary import format_summary, policy_summary

    ch = _channels(B=4, K=2, M=4, N=8, hops=1)
    start = solve("zf_wf", ch, power=1.0, phase_init="ones")
    summary = policy_summary(label="x_heldout", mode="heldout", channels=ch, seed=3, power=1.0, bandwidth_hz=1e9,
                             schemes=["zf_wf", "ao"], policy_rate=start.sum_rate, policy_ms=0.0,
                             single_rate=start.sum_rate, tries=1, refine_steps=1, single_phases=start.phases,
                             polish_solver="ao", polish_iters=3)
    polished = summary["policy_refined"]
    ao = summary["schemes"]["ao"]["mean_sum_rate"]
    for key in ("policy_start", "random_start"):
        assert abs(polished[key]["ratio_to_ao"] - polished[key]["mean_sum_rate"] / ao) < 1e-12
    assert "policy + 3 ao" in format_summary(summary, Path("."))
    off = policy_summary(label="x_heldout", mode="heldout", channels=ch, seed=3, power=1.0, bandwidth_hz=1e9,
                         schemes=["zf_wf"], policy_rate=start.sum_rate, policy_ms=0.0, single_rate=start.sum_rate,
                         tries=1, refine_steps=1, single_phases=start.phases, polish_iters=0)
    assert "policy_refined" not in off


def test_summaries_state_what_the_ris_adds_over_theta_one():
    from ris_thz.evaluation.schemes import format_table, scheme_rows, summarize

    rows = []
    for d, (ref, ao) in {5.0: (2.0, 5.0), 10.0: (1.0, 4.0)}.items():
        rows += scheme_rows("zf_wf", torch.tensor([ref, ref]), bandwidth_hz=1e9, solve_time_ms=0.0, distance_m=d)
        rows += scheme_rows("ao", torch.tensor([ao - 1, ao + 1]), bandwidth_hz=1e9, solve_time_ms=0.0, distance_m=d)
    table = {(e["distance_m"], e["scheme"]): e for e in summarize(rows)}
    assert abs(table[(5.0, "ao")]["ratio_to_theta_one"] - 2.5) < 1e-12  # per distance, against its own zf_wf
    assert abs(table[(10.0, "ao")]["ratio_to_theta_one"] - 4.0) < 1e-12
    assert table[(10.0, "zf_wf")]["theta_one_reference"] == "zf_wf"
    assert "4.00x" in format_table(list(table.values()))
    alone = summarize(scheme_rows("ao", torch.tensor([1.0]), bandwidth_hz=1e9, solve_time_ms=0.0))
    assert "ratio_to_theta_one" not in alone[0]  # no reference, no ratio
