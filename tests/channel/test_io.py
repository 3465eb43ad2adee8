"""Channel-set files (ris_thz.channel.io) and scenario=file: a bit-identical round trip, evaluate on a file equal
to evaluate on the scenario, one-line validation errors naming the field, the train / held-out split."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir

from ris_thz.channel import make_generator, sample_channels
from ris_thz.channel.config import ScenarioConfig, as_scenario_config
from ris_thz.channel.io import (ChannelSetError, UNITS, load_channel_set, read_header, save_channel_set,
                                select_channels)
from ris_thz.config import CONF_DIR
from ris_thz.evaluation import heldout_channels

SMALL = ["hop=2", "users=2", "antennas=4", "ris_elements=16"]


def _compose(app: str, overrides: list[str]):
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        return compose(app, overrides=overrides)


def _scenario(**changes) -> ScenarioConfig:
    base = dict(num_hops=2, users=2, antennas=4, ris_elements=16)
    base.update(changes)
    return ScenarioConfig(**base)


def _export(tmp_path, overrides, name="set.npz"):
    from ris_thz.channel.export import export

    out = tmp_path / name
    export(_compose("export", [*overrides, f"out={out}"]))
    return out


def _same(a, b) -> None:
    assert len(a.H) == len(b.H)
    for x, y in zip(a.H, b.H):
        assert x.dtype == y.dtype and torch.equal(x, y)
    assert torch.equal(a.g, b.g) and torch.equal(a.w, b.w)
    assert torch.equal(a.noise_tensor(), b.noise_tensor())


def test_export_import_is_bit_identical(tmp_path):
    out = _export(tmp_path, ["scenario=paper_aperture", *SMALL, "num_channels=5", "seed=11"])
    scenario = as_scenario_config(_compose("export", ["scenario=paper_aperture", *SMALL]).scenario)
    drawn = heldout_channels(scenario, 5, 11, "cpu")
    loaded = load_channel_set(out)
    _same(drawn, loaded.channels)
    header = read_header(out)
    assert header["sizes"] == {"realisations": 5, "users": 2, "antennas": 4, "ris_elements": [16, 16]}
    assert header["units"] == UNITS and header["provenance"]["seed"] == 11
    assert header["provenance"]["scenario"]["name"] == "paper_aperture"
    # positions of the layout are in the file: BS ULA, RIS elements, the users each realisation served
    assert loaded.positions["bs_positions_m"].shape == (4, 3)
    assert loaded.positions["ris_positions_m_2"].shape == (16, 3)
    users = loaded.positions["user_positions_m"]
    assert users.shape == (5, 2, 3) and torch.equal(users, drawn.meta["user_positions_m"])


def test_complex128_and_one_hop_round_trip(tmp_path):
    ch = sample_channels(_scenario(num_hops=1, dtype="complex128"), 3, generator=make_generator(2))
    save_channel_set(tmp_path / "c.npz", ch, carrier_hz=120e9, bandwidth_hz=12e9)
    _same(ch, load_channel_set(tmp_path / "c.npz").channels)
    ch0 = sample_channels(_scenario(num_hops=0), 3, generator=make_generator(2))
    save_channel_set(tmp_path / "c0.npz", ch0, carrier_hz=120e9, bandwidth_hz=12e9)
    back = load_channel_set(tmp_path / "c0.npz").channels
    assert back.num_hops == 0 and torch.equal(back.w, ch0.w)


def test_shared_hops_are_stored_once_and_expanded(tmp_path):
    ch = sample_channels(_scenario(rician_k_h=float("inf")), 4, generator=make_generator(0))
    assert torch.equal(ch.H[0][0], ch.H[0][3])  # pure LoS BS -> RIS: the same matrix in every realisation
    save_channel_set(tmp_path / "s.npz", ch, carrier_hz=120e9, bandwidth_hz=12e9, shared_hops=True)
    with np.load(tmp_path / "s.npz") as data:
        assert data["H_1"].shape == (1, 16, 4)
    _same(ch, load_channel_set(tmp_path / "s.npz").channels)
    noisy = sample_channels(_scenario(), 4, generator=make_generator(0))  # Rician NLoS: differs per realisation
    with pytest.raises(ChannelSetError, match="^H_1: shared_hops"):
        save_channel_set(tmp_path / "x.npz", noisy, carrier_hz=120e9, bandwidth_hz=12e9, shared_hops=True)


def test_evaluate_on_the_file_gives_the_scenarios_results(tmp_path):
    from ris_thz.evaluate import evaluate

    schemes = "schemes=[zf_no_ris,zf_wf,rzf,align]"
    out = _export(tmp_path, ["scenario=paper_aperture", *SMALL, "num_channels=6", "seed=1234"])
    direct = evaluate(_compose("evaluate", ["scenario=paper_aperture", *SMALL, "num_channels=6", schemes]),
                      tmp_path / "direct")
    from_file = evaluate(_compose("evaluate", ["scenario=file", f"scenario.path={out}", *SMALL, "num_channels=6",
                                               "scenario.channel_set.heldout_fraction=1", schemes]),
                         tmp_path / "file")
    keys = ("scheme", "channel", "sum_rate", "throughput_gbps")
    rows = [{k: r[k] for k in keys if k in r} for r in direct["rows"]]
    assert rows and rows == [{k: r[k] for k in keys if k in r} for r in from_file["rows"]]
    csv_rows = list(csv.DictReader(open(tmp_path / "file" / "results.csv")))
    assert len(csv_rows) == 4 * 6
    assert json.loads((tmp_path / "file" / "summary.json").read_text())["scenario"]["kind"] == "file"


def test_split_heldout_first_train_from_the_rest(tmp_path):
    ch = sample_channels(_scenario(), 8, generator=make_generator(5))
    save_channel_set(tmp_path / "p.npz", ch, carrier_hz=120e9, bandwidth_hz=12e9)
    cs = load_channel_set(tmp_path / "p.npz")
    held = select_channels(cs, 2, split="heldout", heldout_fraction=0.25)
    assert torch.equal(held.w, ch.w[:2]) and held.meta["indices"].tolist() == [0, 1]
    draws = [select_channels(cs, 64, split="train", heldout_fraction=0.25, generator=make_generator(s)) for s in (1, 1, 2)]
    assert torch.equal(draws[0].w, draws[1].w) and not torch.equal(draws[0].w, draws[2].w)  # seeded
    picked = torch.cat([d.meta["indices"] for d in draws])
    assert picked.min() >= 2 and set(picked.tolist()) == set(range(2, 8))  # the held-out two never drawn
    for d in draws:
        assert torch.equal(d.w, ch.w[d.meta["indices"]]) and torch.equal(d.H[1], ch.H[1][d.meta["indices"]])
    with pytest.raises(ValueError, match=r"^num_channels: 3 held-out channels asked, .* holds 2"):
        select_channels(cs, 3, split="heldout", heldout_fraction=0.25)
    with pytest.raises(ValueError, match="^channel_set.heldout_fraction: 1 leaves no training"):
        select_channels(cs, 3, split="train", heldout_fraction=1.0)


def test_training_env_draws_the_files_training_split(tmp_path):
    from ris_thz.envs.factory import scenario_sampler

    ch = sample_channels(_scenario(), 8, generator=make_generator(5))
    save_channel_set(tmp_path / "t.npz", ch, carrier_hz=120e9, bandwidth_hz=12e9)
    sc = _scenario(kind="file", path=str(tmp_path / "t.npz"))
    sc.channel_set.heldout_fraction = 0.5
    drawn = scenario_sampler(sc, "cpu")(16, make_generator(3))
    index = drawn.meta["indices"]
    assert drawn.meta["split"] == "train" and index.min() >= 4
    assert torch.equal(drawn.g, ch.g[index])
    held = heldout_channels(sc, 4, 0, "cpu")
    assert held.meta["split"] == "heldout" and torch.equal(held.w, ch.w[:4])


def test_train_app_runs_on_a_file(tmp_path):
    from ris_thz.training.run import run

    out = _export(tmp_path, ["scenario=paper_aperture", "hop=1", "users=2", "antennas=4", "ris_elements=16",
                             "num_channels=24"])
    cfg = _compose("train", ["scenario=file", f"scenario.path={out}", "hop=1", "users=2", "antennas=4",
                             "ris_elements=16", "budget=smoke", "budget.eval_channels=6", "eval_schemes=[zf_wf]",
                             "num_envs=4", f"out_dir={tmp_path / 'run'}"])
    summary = run(cfg, tmp_path / "run", progress=False)
    # its held-out set is the file's held-out split (the first 25 %: 6 of 24), scored as solve() scores them
    from ris_thz.beamforming import solve

    held = load_channel_set(out).channels[torch.arange(6)]
    expected = float(solve("zf_wf", held, power=10.0).sum_rate.double().mean())
    assert summary["schemes"]["zf_wf"]["mean_sum_rate"] == pytest.approx(expected, rel=1e-6)
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["schemes"]["zf_wf"] == summary["schemes"]["zf_wf"]


# ---- validation: one line, naming the field ----------------------------------------------------------------
def _arrays(tmp_path):
    ch = sample_channels(_scenario(), 3, generator=make_generator(1))
    save_channel_set(tmp_path / "ok.npz", ch, carrier_hz=120e9, bandwidth_hz=12e9)
    with np.load(tmp_path / "ok.npz") as data:
        arrays = {k: data[k] for k in data.files}
    return arrays, json.loads(arrays["header"].tobytes())


def _write(tmp_path, arrays, header=None):
    arrays = dict(arrays)
    if header is not None:
        arrays["header"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    with open(tmp_path / "bad.npz", "wb") as f:
        np.savez(f, **arrays)
    return tmp_path / "bad.npz"


def _header_with(header, path, value):
    out = json.loads(json.dumps(header))
    node = out
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return out


@pytest.mark.parametrize("field, change, message", [
    ("H_2", lambda a: a.update(H_2=a["H_2"][:, :8]), r"^H_2: .*expected shape \[\*, 16, 16\], got \[3, 8, 16\]"),
    ("g", lambda a: a.pop("g"), r"^g: .*missing"),
    ("w", lambda a: a.update(w=a["w"].astype(np.complex128)), r"^w: .*expected dtype complex64"),
    ("w", lambda a: a.update(w=np.where(np.arange(4) == 2, np.nan, a["w"]).astype(np.complex64)),
     r"^w: .*non-finite"),
    ("noise_power_w", lambda a: a.update(noise_power_w=-a["noise_power_w"]), r"^noise_power_w: .*must be > 0"),
    ("noise_power_w", lambda a: a.update(noise_power_w=a["noise_power_w"].astype(np.complex64)),
     r"^noise_power_w: .*float"),
    ("H_1", lambda a: a.update(H_1=np.concatenate([a["H_1"], a["H_1"][:1]])), r"^H_1: .*\[\*, 16, 4\]|^H_1: .*leading"),
    ("subcarrier_hz", lambda a: a.update(subcarrier_hz=np.zeros(1)), r"^subcarrier_hz: .*> 0"),
    ("extra", lambda a: a.update(H_3=a["H_2"]), r"^H_3: .*not an array of the layout"),
    ("user_positions_m", lambda a: a.update(user_positions_m=np.zeros((3, 2))), r"^user_positions_m: .*shape"),
])
def test_each_bad_array_is_one_line_naming_it(tmp_path, field, change, message):
    arrays, _ = _arrays(tmp_path)
    change(arrays)
    with pytest.raises(ChannelSetError, match=message) as err:
        load_channel_set(_write(tmp_path, arrays))
    assert "\n" not in str(err.value) and "bad.npz" in str(err.value)


@pytest.mark.parametrize("path, value, message", [
    (("format",), "other", r"^header.format: "),
    (("version",), 2, r"^header.version: "),
    (("units", "noise_power_w"), "dBm", r"^header.units.noise_power_w: .*expected 'W', got 'dBm'"),
    (("units", "positions"), "cm", r"^header.units.positions: "),
    (("sizes", "users"), 0, r"^header.sizes.users: "),
    (("sizes", "users"), 3, r"^g: .*expected shape \[3, 3, 16\]"),
    (("sizes", "ris_elements"), [16], r"^H_2: .*not an array of the layout for I = 1"),
    (("dtype",), "float32", r"^header.dtype: "),
    (("carrier_hz",), -1.0, r"^header.carrier_hz: "),
])
def test_each_bad_header_field_is_one_line_naming_it(tmp_path, path, value, message):
    arrays, header = _arrays(tmp_path)
    with pytest.raises(ChannelSetError, match=message):
        load_channel_set(_write(tmp_path, arrays, _header_with(header, path, value)))


def test_not_a_channel_set_file(tmp_path):
    (tmp_path / "x.npz").write_text("not a zip")
    with pytest.raises(ChannelSetError, match=r"^path: .*not a \.npz archive"):
        load_channel_set(tmp_path / "x.npz")
    with pytest.raises(ChannelSetError, match=r"^path: .*no such file"):
        load_channel_set(tmp_path / "missing.npz")
    np.savez(tmp_path / "plain.npz", w=np.zeros(3))
    with pytest.raises(ChannelSetError, match=r"^header: .*missing"):
        load_channel_set(tmp_path / "plain.npz")


def test_scenario_file_refuses_mismatched_sizes_and_unread_keys(tmp_path):
    from ris_thz.channel import validate_scenario

    ch = sample_channels(_scenario(), 3, generator=make_generator(1))
    save_channel_set(tmp_path / "f.npz", ch, carrier_hz=120e9, bandwidth_hz=12e9)
    ok = _scenario(kind="file", path=str(tmp_path / "f.npz"))
    validate_scenario(ok)
    for change, message in [(dict(users=3), r"^users: .* holds users=2, the config says 3; pass hop=2 users=2 "
                                             r"antennas=4 ris_elements=16"),
                            (dict(num_hops=1), r"^num_hops: "), (dict(ris_elements=8), r"^ris_elements: "),
                            (dict(bandwidth_hz=1e9), r"^bandwidth_hz: .*12 GHz|^bandwidth_hz: .*1.2e\+10"),
                            (dict(distance_m=5.0), r"^distance_m: has no effect for kind=file"),
                            (dict(path=None), r"^path: must be a channel-set file"),
                            (dict(path=str(tmp_path / "nope.npz")), r"^path: .*no such file")]:
        with pytest.raises(ValueError, match=message):
            validate_scenario(_scenario(**{**dict(kind="file", path=str(tmp_path / "f.npz")), **change}))
    with pytest.raises(ValueError, match=r"^path: has no effect for kind=geometric"):
        validate_scenario(_scenario(path=str(tmp_path / "f.npz")))


def test_export_cli_bad_input_is_one_line_exit_2(tmp_path):
    exists = tmp_path / "e.npz"
    exists.write_text("x")
    for args, message in [([f"out={exists}"], "error: out: "), (["num_channels=0", f"out={tmp_path / 'n.npz'}"],
                                                                 "error: num_channels: "),
                          (["users=3", "scenario=file", f"scenario.path={tmp_path / 'none.npz'}",
                            f"out={tmp_path / 'n.npz'}"], "error: scenario.path: ")]:
        proc = subprocess.run([sys.executable, "-m", "ris_thz.channel.export", *args], capture_output=True,
                              text=True, cwd=tmp_path, timeout=120)
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr.startswith(message) and proc.stderr.count("\n") == 1, proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["e.npz"]  # nothing written
