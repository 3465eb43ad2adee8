"""The configuration reference, generated from the config schemas: ``make docs``.

    python tools/gen_config_docs.py          # write docs/configuration.md and conf/hydra/help/<app>.yaml
    python tools/gen_config_docs.py --check  # exit 1 if a written file differs from what it would write

Where each column comes from (nothing is typed by hand here):

* **key, type**: the dataclass schemas the Hydra configs compose into (``ris_thz.config.TrainConfig`` /
  ``EvaluateConfig``, ``FiguresConfig``, ``ScenarioConfig``, ``EnvConfig``, the agent, network, budget, logger and
  CSI schemas); the type is the field's annotation.
* **default**: the top-level keys from the composed app config (``conf/train.yaml`` etc. may set another value
  than the schema, e.g. evaluate's ``seed``); a group's keys from the schema, with each preset's changes listed
  under the group (the YAML files in ``conf/<group>/``).
* **range**: what the validation states. Every range check of :func:`ris_thz.validation.validate_train_config` /
  ``validate_evaluate_config`` and of the channel's :func:`ris_thz.channel.validate_scenario` (ranges and the
  allowed choices) is recorded while they run on the composed defaults (each agent preset, and the cell user
  layout). Rules written inline elsewhere (the env's choices, the RIS amplitude parameters) are not recorded:
  their help text names them.
* **help**: the field's trailing ``# comment`` in the schema source, else the comment block right above the
  field, else its entry in the class docstring's ``Attributes:``, else the YAML line's comment; an app's YAML
  comment that adds to it is appended. A key with none of these has an empty help cell (listed by ``--missing``).

The apps' ``--help`` (``conf/hydra/help/<app>.yaml``, a Hydra help template) shows the preset groups and the
top-level keys, one line each, from the same tables.
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import io
import math
import re
import sys
import textwrap
import tokenize
import typing
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from omegaconf import DictConfig, OmegaConf  # noqa: E402

import ris_thz.config as rc  # noqa: E402
from ris_thz.agents.config import (BudgetConfig, DDPGConfig, GNNConfig, MLPConfig, SumRateConfig,  # noqa: E402
                                   TD3Config)
from ris_thz.channel.config import AbsorptionConfig, ChannelSetConfig, RaytraceConfig, ScenarioConfig  # noqa: E402
from ris_thz.channel.network import NetworkConfig  # noqa: E402
from ris_thz.channel.csi import CSIConfig  # noqa: E402
from ris_thz.envs.config import EnvConfig  # noqa: E402
from ris_thz.experiments.config import CurveSpec, FigureConfig, FiguresConfig, PanelSpec, PolicySpec  # noqa: E402

CONF = ROOT / "conf"
DOC = ROOT / "docs" / "configuration.md"
HELP_DIR = CONF / "hydra" / "help"
APPS = {"train": rc.TrainConfig, "evaluate": rc.EvaluateConfig, "figures": FiguresConfig}
APP_TEXT = {
    "train": "one training run of any agent",
    "evaluate": "classical schemes (and a trained policy) on one seeded held-out channel set",
    "figures": "the paper's figures: PNG + CSV + REPORT.md",
}
NODES = {"scenario", "env", "agent", "network", "budget", "logger", "csi", "figure"}  # nested, documented apart
SHORT_KEYS = [f.name for f in dataclasses.fields(rc.PaperKnobs)]
# the groups a user picks from, in the order the reference shows them
GROUPS = ["scenario", "agent", "network", "budget", "env", "logger", "experiment", "hpo", "hydra/launcher"]
ADDED = ("experiment", "hpo")  # groups added with +<group>=<preset> (no default choice)
SCHEMAS = [  # (config path, heading, schema, the composed config whose checks give the ranges)
    ("scenario", "scenario", ScenarioConfig, "train"),
    ("scenario.absorption", "scenario.absorption", AbsorptionConfig, "train"),
    ("scenario.channel_set", "scenario.channel_set (kind=file | raytraced)", ChannelSetConfig, "train"),
    ("scenario.raytrace", "scenario.raytrace (kind=raytraced)", RaytraceConfig, "train"),
    ("scenario.network", "scenario.network (kind=network)", NetworkConfig, "train"),
    ("csi", "csi", CSIConfig, "train"),
    ("env", "env", EnvConfig, "train"),
    ("agent", "agent: `ddpg`, `ddpg_paper` (DDPGConfig)", DDPGConfig, "agent=ddpg"),
    ("agent", "agent: `td3` (TD3Config)", TD3Config, "agent=td3"),
    ("agent", "agent: `sumrate` (SumRateConfig)", SumRateConfig, "agent=sumrate"),
    ("network", "network: `small`, `paper`, `large` (MLPConfig)", MLPConfig, "agent=ddpg"),
    ("network", "network: `gnn` (GNNConfig)", GNNConfig, "agent=sumrate"),
    ("budget", "budget", BudgetConfig, "train"),
    ("logger", "logger", rc.LoggerConfig, "train"),
    ("figure", "figure (figures app, filled in by `+experiment=fig_*`)", FigureConfig, None),
    ("figure.policy", "figure.policy", PolicySpec, None),
    ("figure.panels[]", "figure.panels[] (one subplot)", PanelSpec, None),
    ("figure.panels[].curves[]", "figure.panels[].curves[] (one line)", CurveSpec, None),
]


# ---- help text from the sources --------------------------------------------------------------------------
def _comment_text(tok: str) -> str:
    return tok.lstrip("#").strip()


def _own_fields(cls: type) -> list[str]:
    return list(cls.__dict__.get("__annotations__", {}))


def source_help(cls: type) -> dict[str, str]:
    """Field -> help of ``cls`` and its bases: trailing comment, else the comment block right above, else the
    docstring's ``Attributes:`` entry."""
    out: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        own = set(_own_fields(klass))
        docs = docstring_attributes(klass)
        lines = inspect.getsource(klass).splitlines()
        trailing: dict[str, str] = {}
        for tok in tokenize.generate_tokens(io.StringIO("\n".join(lines) + "\n").readline):
            if tok.type == tokenize.COMMENT:
                row = tok.start[0] - 1
                m = re.match(r"^    (\w+)\s*:", lines[row])
                if m and m.group(1) in own and tok.start[1] > 4:
                    trailing[m.group(1)] = _comment_text(tok.string)
        for row, line in enumerate(lines):
            m = re.match(r"^    (\w+)\s*:", line)
            if not m or m.group(1) not in own:
                continue
            name = m.group(1)
            above = []
            r = row - 1
            while r >= 0 and re.match(r"^    #", lines[r]):
                above.insert(0, _comment_text(lines[r].strip()))
                r -= 1
            text = trailing.get(name) or " ".join(above) or docs.get(name, "")
            if text:
                out[name] = text
    return out


def docstring_attributes(cls: type) -> dict[str, str]:
    """``Attributes:`` of a Google-style class docstring: name -> its text (continuation lines joined)."""
    doc = inspect.cleandoc(cls.__dict__.get("__doc__") or "")
    if "Attributes:" not in doc:
        return {}
    out: dict[str, str] = {}
    name = None
    for line in doc.split("Attributes:", 1)[1].splitlines():
        m = re.match(r"^    (\w+): ?(.*)$", line)
        if m:
            name = m.group(1)
            out[name] = m.group(2).strip()
        elif name and line.startswith("        "):
            out[name] += " " + line.strip()
        elif line.strip() and not line.startswith(" "):
            break
    return out


def yaml_comments(path: Path) -> tuple[str, dict[str, str]]:
    """(the first paragraph of the file's leading comment, top-level key -> its line comment, continuation comment
    lines joined)."""
    header, comments, last, col = [], {}, None, None
    started = in_header = False
    for line in path.read_text().splitlines():
        if not started and line.startswith("#"):
            text = _comment_text(line)
            if text.startswith("@package"):
                continue
            if not text and header:
                in_header = True  # the first paragraph only: the rest is usage examples
            if not in_header and text:
                header.append(text)
            continue
        started = True
        m = re.match(r"^([A-Za-z_]\w*):(.*?)(\s#\s?(.*))?$", line)
        if m and m.group(4) is not None and not _in_quotes(m.group(2)):
            last, col = m.group(1), line.index(m.group(3)) + 1
            comments[last] = m.group(4).strip()
            continue
        stripped = line.lstrip()
        if last and stripped.startswith("#") and len(line) - len(stripped) >= col - 1 > 0:
            comments[last] += " " + _comment_text(stripped)
            continue
        last = None
    return " ".join(header), comments


def _in_quotes(value: str) -> bool:
    return value.count('"') % 2 == 1 or value.count("'") % 2 == 1


# ---- defaults: the composed app configs ----------------------------------------------------------------
def compose(app: str, overrides: list[str] | None = None, hydra_node: bool = False) -> DictConfig:
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(CONF), version_base=None):
        return hydra_compose(config_name=app, overrides=overrides or [], return_hydra_config=hydra_node)


# ---- ranges: what the validation states ----------------------------------------------------------------
def recorded_ranges(cfg: DictConfig, validate) -> dict[str, list[str]]:
    """Path -> the requirements the validation checks there, recorded while it runs on ``cfg``."""
    seen: dict[str, list[str]] = {}

    def note(path, text):
        seen.setdefault(path, [])
        if text not in seen[path]:
            seen[path].append(text)

    import ris_thz.channel.ranges as channel_ranges
    import ris_thz.validation as app_rules
    import ris_thz.channel.scenario as scenario_rules
    from ris_thz.schema import Checks, describe

    number, integers, physical = Checks.number, Checks.integers, channel_ranges.check_physical
    check, choice = scenario_rules._check, scenario_rules._choice

    def number_rec(self, path, **kw):
        note(path, describe(lo=kw.get("lo"), hi=kw.get("hi_text") or kw.get("hi"), lo_open=kw.get("lo_open", False),
                                hi_open=kw.get("hi_open", False), integer=kw.get("integer", False),
                                none=kw.get("none", False), inf=kw.get("inf", False), note=kw.get("note", "")))
        return number(self, path, **kw)

    def integers_rec(self, path, *, lo, min_len=1):
        note(path, f"a list of at least {min_len} integer(s) >= {lo}")
        return integers(self, path, lo=lo, min_len=min_len)

    def physical_rec(c, path, *, lo=None, hi=None, requirement):
        note(path, requirement)
        return physical(c, path, lo=lo, hi=hi, requirement=requirement)

    def check_rec(name, ok, requirement, value):  # the channel's own rules (validate_scenario)
        note(f"scenario.{name}", requirement)
        return check(name, ok, requirement, value)

    def choice_rec(name, value, allowed):
        note(f"scenario.{name}", "one of " + ", ".join(map(str, allowed)))
        return choice(name, value, allowed)

    Checks.number, Checks.integers = number_rec, integers_rec
    app_rules.check_physical = channel_ranges.check_physical = physical_rec
    scenario_rules._check, scenario_rules._choice = check_rec, choice_rec
    try:
        validate(cfg)
    finally:
        Checks.number, Checks.integers = number, integers
        app_rules.check_physical = channel_ranges.check_physical = physical
        scenario_rules._check, scenario_rules._choice = check, choice
    return seen


class Ranges:
    """Ranges per composed config (``train``, ``evaluate``, ``agent=<preset>``) and config path."""

    def __init__(self):
        train = compose("train")
        self.cfgs = {"train": train, "evaluate": compose("evaluate")}
        for agent in ("ddpg", "td3", "sumrate"):
            self.cfgs[f"agent={agent}"] = compose("train", [f"agent={agent}"])
        self.validate = {name: rc.validate_train_config for name in self.cfgs}
        self.validate["evaluate"] = self.cfg_evaluate
        self.rec = {name: recorded_ranges(cfg, self.validate[name]) for name, cfg in self.cfgs.items()}
        cell = recorded_ranges(compose("train", ["scenario.user_layout=cell"]), rc.validate_train_config)
        for path, texts in cell.items():
            for text in texts:
                self.rec["train"].setdefault(path, [])
                if text not in self.rec["train"][path]:
                    self.rec["train"][path].append(text)

    @staticmethod
    def cfg_evaluate(cfg):
        rc.validate_evaluate_config(cfg)

    def of(self, source: str, path: str, numeric: bool) -> str:
        texts = [t for t in self.rec[source].get(path, []) if t not in ("a finite number", "a number (inf allowed)")]
        if not texts:
            texts = self.rec[source].get(path, [])
        return "; ".join(texts)


# ---- rendering ------------------------------------------------------------------------------------------
def fmt_value(value) -> str:
    if isinstance(value, DictConfig) or OmegaConf.is_config(value):
        value = OmegaConf.to_container(value, resolve=False)
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "inf" if math.isinf(value) else repr(value)
    if isinstance(value, list):
        return "[" + ", ".join(fmt_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {fmt_value(v)}" for k, v in value.items()) + "}"
    return str(value)


def schema_default(f: dataclasses.Field):
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        value = f.default_factory()
        return "(see below)" if dataclasses.is_dataclass(value) else value
    return None


def fmt_type(f: dataclasses.Field) -> str:
    t = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
    return t.replace("typing.", "")


def cell(text: str) -> str:
    return text.replace("``", "`").replace("|", "\\|").replace("\n", " ")


def code(text: str) -> str:
    return f"`{text}`" if text else ""


def is_numeric(f: dataclasses.Field) -> bool:
    return any(n in fmt_type(f) for n in ("int", "float")) and "list" not in fmt_type(f)


def presets(group: str) -> list[tuple[str, str, dict]]:
    """(name, the file's leading comment, its top-level keys) of every preset of ``group``."""
    import yaml

    out = []
    for path in sorted((CONF / group).glob("*.yaml")):
        header, _ = yaml_comments(path)
        data = yaml.safe_load(path.read_text()) or {}
        data.pop("defaults", None)
        out.append((path.stem, header, data))
    return out


def group_defaults() -> dict[str, dict[str, str]]:
    """App -> group -> the preset its config selects."""
    out = {}
    for app in APPS:
        runtime = compose(app, hydra_node=True).hydra.runtime.choices
        out[app] = {g: runtime.get(g) for g in GROUPS if runtime.get(g)}
        if "network@_global_.network" in runtime:  # the agent preset's network
            out[app]["network"] = runtime["network@_global_.network"]
    return out


def top_level_rows(ranges: Ranges):
    """(key, {app: default}, type, range, help) of every top-level key of the three apps."""
    fields: dict[str, dataclasses.Field] = {}
    owners: dict[str, list[str]] = {}
    for app, schema in APPS.items():
        for f in dataclasses.fields(schema):
            if f.name in NODES:
                continue
            fields.setdefault(f.name, f)
            owners.setdefault(f.name, []).append(app)
    helps = {}
    for schema in APPS.values():
        for name, text in source_help(schema).items():
            helps.setdefault(name, text)
    yaml_help = {app: yaml_comments(CONF / f"{app}.yaml")[1] for app in APPS}
    composed = {app: compose(app) for app in APPS}
    order = SHORT_KEYS + [k for k in fields if k not in SHORT_KEYS]
    rows = []
    for key in order:
        f = fields[key]
        defaults = {}
        for app in APPS:
            if app in owners[key]:
                node = composed[app]._get_node(key)
                if node is not None and node._is_interpolation():  # a resolver default: its value in this app
                    defaults[app] = fmt_value(OmegaConf.to_container(composed[app], resolve=True)[key])
                else:
                    defaults[app] = fmt_value(node._value() if node is not None else None)
        base = text = helps.get(key, "")
        notes = {app: yaml_help[app][key] for app in APPS if yaml_help[app].get(key)}
        for app in APPS:
            extra = yaml_help[app].get(key)
            if not extra or extra in text:
                continue
            if not text and app == owners[key][0]:
                text = extra
            else:
                text = f"{text} ({app}.yaml: {extra})" if text else f"{app}.yaml: {extra}"
        source = "evaluate" if owners[key] == ["evaluate"] else "train"
        if key in composed["train"] or key in composed["evaluate"]:
            rng = ranges.of(source, key, is_numeric(f)) if source in ranges.cfgs else ""
        else:
            rng = ""
        rows.append((key, defaults, fmt_type(f), rng, text, base, notes))
    return rows


def schema_rows(path: str, schema: type, source: str | None, ranges: Ranges):
    helps = source_help(schema)
    if path == "env":  # the preset's one-line comments where the docstring says nothing
        for k, v in yaml_comments(CONF / "env" / "default.yaml")[1].items():
            helps.setdefault(k, v)
    rows = []
    for f in dataclasses.fields(schema):
        full = f"{path}.{f.name}"
        rng = ranges.of(source, full, is_numeric(f)) if source else ""
        rows.append((f.name, fmt_value(schema_default(f)), fmt_type(f), rng, helps.get(f.name, "")))
    return rows


def render() -> tuple[str, dict[str, str], list[str]]:
    """(docs/configuration.md, app -> its --help YAML, the keys without help)."""
    ranges = Ranges()
    choices = group_defaults()
    missing: list[str] = []
    md = ["# Configuration reference", "",
          "<!-- Generated by `make docs` (tools/gen_config_docs.py) from the config schemas and conf/: do not edit. -->",
          "",
          "Every key the apps accept, its default, type, the range the validation enforces and its help text, taken",
          "from the dataclass schemas in `ris_thz/` and the presets in `conf/` (how: `tools/gen_config_docs.py`).",
          "Set a key on the command line as `key=value` (`scenario.noise_figure_db=7`); pick a preset with",
          "`group=preset` (`scenario=paper`). `python -m ris_thz.<app> --help` prints the short version;",
          "`--cfg job` prints the composed config of a command line.",
          "",
          "- [Preset groups](#preset-groups)",
          "- [Top-level keys](#top-level-keys)"]
    for path, heading, _, _ in SCHEMAS:
        md.append(f"- [{heading.split(' (')[0]}](#{anchor(heading)})")
    md += ["", "## Preset groups", "",
           "| group | presets | train | evaluate | figures |", "|---|---|---|---|---|"]
    for g in GROUPS:
        names = [p[0] for p in presets(g)]
        md.append(f"| `{g}` | {', '.join(code(n) for n in names)} | "
                  + " | ".join(code(choices[a].get(g, "")) if choices[a].get(g) else "—" for a in APPS) + " |")
    md += ["", "`experiment` and `hpo` presets are added with `+experiment=<name>` / `+hpo=<name>` (an Optuna "
           "search, the `hpo` extra: [sweeps.md](sweeps.md)); the agent preset brings its network "
           "(`sumrate`: `gnn`; the DDPG family: `small`), `network=<preset>` replaces it.", ""]
    for g in GROUPS:
        md += [f"### `{g}` presets", "", "| preset | what it is | keys it sets |", "|---|---|---|"]
        for name, header, data in presets(g):
            keys = ", ".join(f"`{k}={fmt_value(v)}`" for k, v in data.items() if k not in ("name", "_target_"))
            if g in ADDED:
                keys = ""
            md.append(f"| `{name}` | {cell(header)} | {cell(keys)} |")
        md.append("")
    md += ["## Top-level keys", "",
           "The first block are the paper's symbols (short keys); the scenario and the agent presets interpolate",
           "them (`scenario.num_hops: ${hop}`). `—`: the app has no such key.", "",
           "| key | train | evaluate | figures | type | range | help |", "|---|---|---|---|---|---|---|"]
    top = top_level_rows(ranges)
    for key, defaults, typ, rng, text, _, _ in top:
        if not text:
            missing.append(key)
        md.append(f"| `{key}` | " + " | ".join(code(cell(defaults[a])) if a in defaults else "—" for a in APPS)
                  + f" | {code(cell(typ))} | {cell(rng)} | {cell(text)} |")
    md.append("")
    for path, heading, schema, source in SCHEMAS:
        md += [f"## {heading}", "", f"Schema: `{schema.__module__}.{schema.__qualname__}`.", "",
               "| key | default | type | range | help |", "|---|---|---|---|---|"]
        for name, default, typ, rng, text in schema_rows(path, schema, source, ranges):
            if not text:
                missing.append(f"{path}.{name}")
            md.append(f"| `{path}.{name}` | {code(cell(default))} | {code(cell(typ))} | {cell(rng)} | {cell(text)} |")
        md.append("")
    helps = {app: help_yaml(app, top, choices[app]) for app in APPS}
    return "\n".join(md).rstrip() + "\n", helps, missing


def anchor(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces -> '-'."""
    text = re.sub(r"[^\w\- ]", "", heading.lower())
    return text.replace(" ", "-")


def one_line(text: str, width: int) -> str:
    text = re.sub(r"\s+", " ", text).strip()
    if len(text) > width and "; " in text[:width]:
        text = text[: text.rindex("; ", 0, width)]
    return text if len(text) <= width else text[: width - 1].rstrip() + "…"


def help_yaml(app: str, top, chosen: dict[str, str]) -> str:
    lines = [f"python -m ris_thz.{app}: {APP_TEXT[app]}.", "",
             f"  python -m ris_thz.{app} [group=preset ...] [key=value ...]     (-m: a multirun sweep)", "",
             "Preset groups (group=preset; * = this app's default):"]
    for g in GROUPS:
        names = [p[0] for p in presets(g)]
        if app == "evaluate" and g not in ("scenario", "hydra/launcher"):
            continue
        if g == "experiment" and app == "evaluate":
            continue
        if g == "hpo" and app != "train":  # a search over training runs
            continue
        label = f"+{g}" if g in ADDED else g
        lines.append(f"  {label:<16}" + ", ".join(n + ("*" if chosen.get(g) == n else "") for n in names))
    short = [r for r in top if app in r[1] and r[0] in SHORT_KEYS]
    other = [r for r in top if app in r[1] and r[0] not in SHORT_KEYS]
    for title, rows in (("Short keys (the paper's symbols; default, then meaning):", short),
                        ("Other top-level keys:", other)):
        lines += ["", title]
        for key, defaults, _, _, _, base, notes in rows:  # this app's YAML comment where the schema says nothing
            default = one_line(defaults[app], 24)
            lines.append((f"  {key:<18}{default:<9} " + one_line(base or notes.get(app, ""), 70)).rstrip())
    nested = "scenario.*, csi.*" if app == "evaluate" else "scenario.*, env.*, agent.*, network.*, budget.*, logger.*, csi.*"
    lines += ["", f"Nested keys ({nested}): every key with its default, type, range and help",
              "in docs/configuration.md; --cfg job prints the composed config.",
              "", "Hydra flags:", "$FLAGS_HELP"]
    body = "\n".join(lines)
    if "${" in body or "$" in body.replace("$FLAGS_HELP", ""):
        raise ValueError(f"{app}: a '$' in the help text would be read as a template placeholder")
    out = [f"# --help of python -m ris_thz.{app}. Generated by `make docs` (tools/gen_config_docs.py) from the",
           "# config schemas and conf/: do not edit.",
           "app_name: ris_thz." + app,
           "header: ''",
           "footer: ''",
           "template: |-"]
    out += ["  " + line if line else "" for line in body.splitlines()]
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if a file differs from its generated text")
    parser.add_argument("--missing", action="store_true", help="list the keys that have no help text")
    args = parser.parse_args(argv)
    md, helps, missing = render()
    files = {DOC: md, **{HELP_DIR / f"{app}.yaml": text for app, text in helps.items()}}
    if args.missing:
        print("\n".join(missing))
    stale = [p for p, text in files.items() if not p.exists() or p.read_text() != text]
    if args.check:
        for p in stale:
            print(f"stale: {p.relative_to(ROOT)} (run make docs)", file=sys.stderr)
        return 1 if stale else 0
    for p, text in files.items():
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    print(f"wrote {DOC.relative_to(ROOT)} and {len(helps)} help templates; {len(missing)} keys without help")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
