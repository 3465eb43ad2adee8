"""ris_thz.schema: a config dataclass from a plain mapping (the OmegaConf structured merge as the reference twin),
and the one range checker every package's ranges use."""

from __future__ import annotations

import dataclasses
import logging

import pytest
from omegaconf import OmegaConf

from ris_thz.channel.config import ScenarioConfig, as_scenario_config
from ris_thz.envs import EnvConfig
from ris_thz.schema import ABSENT, Checks, from_mapping, rng

CASES = [
    {},
    {"num_hops": 1, "users": 2, "tx_power_w": 3, "rician_k_h": float("inf"), "ris_rows": None},
    {"distance_m": 7, "absorption": {"model": "none", "temperature_k": 300}, "kind": "iid", "snr_db": 20},
    {"network": {"positions": [[1.0, 2.0, 3.0], [4.5, 5.0, 6.0]], "orientations_deg": [0, 90]},
     "raytrace": {"origin_m": [0, 1, 2], "user_positions_m": [[1.0, 2.0, 3.0]]}, "channel_set": {"heldout_fraction": 0}},
]


@pytest.mark.parametrize("data", CASES)
def test_from_mapping_matches_the_structured_merge(data):
    """Same dataclass, field types included (ints into float fields become floats, nested lists too)."""
    ref = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(ScenarioConfig), data))
    got = from_mapping(ScenarioConfig, data)
    assert got == ref
    for f in dataclasses.fields(ScenarioConfig):
        assert type(getattr(got, f.name)) is type(getattr(ref, f.name)), f.name
    assert all(type(v) is float for row in got.network.positions for v in row)
    assert all(type(v) is float for v in got.network.orientations_deg + got.raytrace.origin_m)
    # a composed node is a mapping too: read key by key, its interpolations resolved
    node = OmegaConf.create({"hop": 3, "scenario": {**data, "num_hops": "${hop}"}})
    assert as_scenario_config(node.scenario) == dataclasses.replace(ref, num_hops=3)


def test_from_mapping_refuses_unknown_keys_and_wrong_types():
    with pytest.raises(ValueError, match=r"^scenario\.absorption\.modle: not a field of AbsorptionConfig"):
        as_scenario_config({"absorption": {"modle": "none"}})
    with pytest.raises(ValueError, match=r"^scenario\.users: expected an integer, got 'many'"):
        as_scenario_config({"users": "many"})
    with pytest.raises(ValueError, match=r"^norm_seed: expected an integer, got 1.5"):
        from_mapping(EnvConfig, {"norm_seed": 1.5})
    sc = ScenarioConfig(users=3)
    assert as_scenario_config(sc) is sc and as_scenario_config(sc, users=5).users == 5


def test_checks_name_the_key_and_the_range(caplog):
    c = Checks({"a": {"x": 2.0, "n": 0, "s": None, "w": [4, 0]}}, key_of=lambda p: p.split(".")[-1])
    assert c.value("a.x") == 2.0 and c.value("a.nope") is ABSENT and c.number("a.nope", lo=0) is None
    assert c.number("a.x", lo=0, hi=2) == 2.0
    with pytest.raises(ValueError, match=r"^x: must be a finite number in \[0, 2\), got 2.0$"):
        c.number("a.x", lo=0, hi=2, hi_open=True)
    with pytest.raises(ValueError, match=r"^n: must be an integer >= 1, got 0$"):
        c.number("a.n", lo=1, integer=True)
    assert c.number("a.s", lo=0, none=True) is None
    with pytest.raises(ValueError, match=r"^w: must be a list of at least 1 integer\(s\) >= 1, got \[4, 0\]$"):
        c.integers("a.w", lo=1)
    with caplog.at_level(logging.WARNING):
        c.warn("a.x", "large")
    assert "x: large" in caplog.text


def test_field_ranges_are_checked_from_the_metadata():
    @dataclasses.dataclass
    class S:
        p: float = dataclasses.field(default=0.5, metadata=rng(lo=0, hi=1))
        q: int = dataclasses.field(default=1, metadata=rng(lo=1, integer=True))
        free: float = 3.0

    Checks({"s": {"p": 1.0, "q": 4, "free": -9.0}}).fields(S, "s")
    with pytest.raises(ValueError, match=r"^s\.q: must be an integer >= 1, got 0$"):
        Checks({"s": {"p": 0.5, "q": 0}}).fields(S, "s")
