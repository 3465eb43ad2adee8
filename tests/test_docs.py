"""The documentation stays true: the generated configuration reference and --help templates match the schemas,
every relative link in README.md and docs/*.md resolves, README stays a front page, and --help shows the short
keys and no Hydra schema entries."""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)\)")


def _generator():
    spec = importlib.util.spec_from_file_location("gen_config_docs", ROOT / "tools" / "gen_config_docs.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_generated_files_are_current():
    gen = _generator()
    md, helps, _ = gen.render()
    assert (ROOT / "docs" / "configuration.md").read_text() == md, "docs/configuration.md is stale: run make docs"
    for app, text in helps.items():
        assert (ROOT / "conf" / "hydra" / "help" / f"{app}.yaml").read_text() == text, f"{app} --help: run make docs"


def _anchors(path: Path) -> set[str]:
    """GitHub's heading anchors of a Markdown file (outside code fences)."""
    out, fence = set(), False
    for line in path.read_text().splitlines():
        if line.startswith("```"):
            fence = not fence
        m = None if fence else re.match(r"^#{1,6} (.*)$", line)
        if m:
            text = re.sub(r"[^\w\- ]", "", m.group(1).strip().lower())
            out.add(text.replace(" ", "-"))
    return out


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(page):
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)
    bad = []
    for target in LINK.findall(text):
        if re.match(r"^[a-z]+:", target):  # http:, https:, mailto:
            continue
        file_part, _, anchor = target.partition("#")
        dest = (page.parent / file_part).resolve() if file_part else page
        if not dest.exists():
            bad.append(f"{target}: no such file")
        elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
            bad.append(f"{target}: no such heading")
    assert not bad, bad


def test_readme_is_a_front_page():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 200
    assert "make train" in lines[3] and "make test" in lines[4]  # the two commands first
    assert "python -m ris_thz.train hop=2 users=32" in "\n".join(lines)  # the design card's command


@pytest.mark.parametrize("app", ["train", "evaluate", "figures"])
def test_help_lists_short_keys_not_schemas(app):
    env = {**os.environ, "WANDB_MODE": "disabled"}
    out = subprocess.run([sys.executable, "-m", f"ris_thz.{app}", "--help"], capture_output=True, text=True,
                         cwd=ROOT, env=env, timeout=120)
    assert out.returncode == 0, out.stderr
    for key in ("hop", "users", "antennas", "ris_elements", "tx_power_w", "distance", "csi_nmse"):
        assert re.search(rf"^  {key} ", out.stdout, re.M), f"{key} missing from {app} --help"
    assert "_schema" not in out.stdout
    assert "docs/configuration.md" in out.stdout
