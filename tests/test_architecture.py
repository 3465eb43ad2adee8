"""The dependency direction of the package, kept by a test (AST over ris_thz/, no imports executed):

    channel -> system -> beamforming | envs -> agents -> preflight -> config | validation -> evaluation -> training
    -> experiments -> apps

(``config`` holds the schemas of every group and the effective-config rules, so it sits above the layers whose
dataclasses it collects.)

A module may import its own layer and lower layers only; no app imports another app; the utilities
(rundir, checkpoint, logger, runtime, schema) import no other ris_thz module; there are no import cycles between
modules. Below training/ and experiments/ no module imports omegaconf: those layers receive dataclasses, and the
composed DictConfig is converted above them."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent / "ris_thz"
UTILITIES = {"ris_thz", "ris_thz.rundir", "ris_thz.checkpoint", "ris_thz.logger", "ris_thz.runtime",
             "ris_thz.schema"}  # schema: dataclass from a mapping, the ground floor of every package's config
APPS = {"ris_thz.train", "ris_thz.evaluate", "ris_thz.figures",  # python -m ris_thz.<app>
        "ris_thz.channel.export"}  # python -m ris_thz.channel.export: any scenario into a channel-set file
# Level of each top-level name; beamforming | envs are peers drawn side by side, envs may call the solvers.
LEVELS = {"channel": 0, "system": 1, "beamforming": 2, "envs": 2.5, "agents": 3, "config": 4, "validation": 4, "preflight": 3.5,
          "evaluation": 5, "training": 6, "experiments": 7,
          "sweep": 8, "hpo": 8}  # preflight: memory estimates from a config; sweep: the apps' multirun summary (a Hydra
# callback); hpo: the Optuna study of a search (resume, report; a Hydra callback); validation: the apps' rules
# on a composed config, beside config


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def level(module: str) -> float:
    if module in APPS:
        return 100
    if module in UTILITIES:
        return -1
    return LEVELS[module.split(".")[1]]


def imports(path: Path, source: str | None = None) -> set[str]:
    """ris_thz modules imported by ``path`` (absolute and relative, top level and inside functions);
    ``source`` replaces the file's text (for the checker's own test)."""
    me = module_name(path)
    package = me if path.name == "__init__.py" else me.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text() if source is None else source)):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("ris_thz")}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.startswith("ris_thz"):
                # "from . import x" / "from .pkg import mod": the imported name may be a submodule
                for alias in node.names:
                    sub = f"{target}.{alias.name}"
                    out.add(sub if (ROOT.parent / Path(*sub.split("."))).with_suffix(".py").exists()
                            or (ROOT.parent / Path(*sub.split(".")) / "__init__.py").exists() else target)
    out.discard(me)
    return out


MODULES = {module_name(p): p for p in sorted(ROOT.rglob("*.py"))}
GRAPH = {m: {i for i in imports(p) if i in MODULES} for m, p in MODULES.items()}


def test_layers_cover_every_module():
    for m in MODULES:
        level(m)  # KeyError for a module outside the declared layers


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_import_goes_up(module):
    me = level(module)
    if module in UTILITIES:  # utilities import nothing of ris_thz but each other
        bad = sorted(i for i in GRAPH[module] if i not in UTILITIES)
    else:
        bad = sorted(i for i in GRAPH[module] if level(i) > me)
    assert not bad, f"{module} (level {me}) imports higher layers: {bad}"


def test_no_app_imports_another_app():
    for app in APPS:
        assert not (GRAPH[app] & (APPS - {app})), f"{app} imports {sorted(GRAPH[app] & APPS)}"


def test_no_import_cycles():
    seen, stack = set(), []

    def visit(m):
        if m in stack:
            cycle = stack[stack.index(m):] + [m]
            raise AssertionError("import cycle: " + " -> ".join(cycle))
        if m in seen:
            return
        stack.append(m)
        for n in GRAPH[m]:
            if not m.startswith(n + "."):  # a submodule importing its own package is how packages work
                visit(n)
        stack.pop()
        seen.add(m)

    for m in sorted(MODULES):
        visit(m)


def test_the_checker_sees_a_violation():
    """Relative imports resolve to modules, and an upward import is flagged."""
    fake = ROOT / "system.py"
    assert imports(fake) >= {"ris_thz.channel.random"}
    found = imports(fake, "from .evaluation import heldout_set\ndef f():\n    from .training.run import run\n")
    assert found == {"ris_thz.evaluation", "ris_thz.training.run"}
    assert all(level(m) > level("ris_thz.system") for m in found)
    sub = ROOT / "training" / "run.py"
    assert imports(sub, "from ..evaluation.summary import policy_summary\nfrom . import ddpg\n") == {
        "ris_thz.evaluation.summary", "ris_thz.training.ddpg"}


# layers that receive dataclasses only (the composed DictConfig is converted in config / training / experiments)
NO_OMEGACONF = ("channel", "system", "beamforming", "envs", "agents", "evaluation")
# apps inside those layers that compose a Hydra config themselves
OMEGACONF_APPS = {"ris_thz.channel.export"}


def external_imports(source: str) -> set[str]:
    """Top-level names of the non-relative imports in ``source`` (top level and inside functions)."""
    out = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            out.add(node.module.split(".")[0])
    return out


def hydra_users(modules: dict[str, Path]) -> list[str]:
    """Modules of the :data:`NO_OMEGACONF` layers (apps aside) that import omegaconf or hydra."""
    return sorted(m for m, p in modules.items() if m.split(".")[1:2] and m.split(".")[1] in NO_OMEGACONF
                  and m not in OMEGACONF_APPS and external_imports(p.read_text()) & {"omegaconf", "hydra"})


def test_no_omegaconf_below_training():
    bad = hydra_users(MODULES)
    assert not bad, f"these modules import omegaconf / hydra below training and experiments: {bad}"


def test_the_omegaconf_checker_sees_a_violation(tmp_path):
    """An omegaconf import inside a function of a channel module is flagged; one in experiments/ is not."""
    assert external_imports("def f():\n    from omegaconf import OmegaConf\n") == {"omegaconf"}
    assert external_imports("import omegaconf.errors\nfrom .config import x\n") == {"omegaconf"}
    (tmp_path / "a.py").write_text("import torch\ndef f(cfg):\n    from omegaconf import DictConfig\n")
    (tmp_path / "b.py").write_text("from omegaconf import OmegaConf\n")
    fake = {"ris_thz.channel.fake": tmp_path / "a.py", "ris_thz.experiments.fake": tmp_path / "b.py",
            "ris_thz.channel.export": tmp_path / "b.py"}
    assert hydra_users(fake) == ["ris_thz.channel.fake"]


TESTS = Path(__file__).resolve().parent
# folders of the test tree besides the package's own layers: the apps (train / evaluate / figures and their run
# dirs, sweeps, CLI errors) and the benchmarks' bookkeeping; project-wide checks sit at the top
TEST_ONLY_FOLDERS = {"apps", "benchmarks"}


def test_the_test_tree_mirrors_the_package():
    """Each test file sits in the folder of the layer it tests (tests/channel/ for ris_thz/channel/, ...), and no
    test file is named after an issue: the tree reads like the package, not like its history."""
    layers = {name for name in LEVELS if (ROOT / name).is_dir() or (ROOT / f"{name}.py").is_file()}
    for path in TESTS.rglob("test_*.py"):
        folder = path.parent.relative_to(TESTS).parts
        assert len(folder) <= 1, path
        if folder:
            assert folder[0] in layers | TEST_ONLY_FOLDERS, f"{path}: tests/{folder[0]}/ mirrors no layer of ris_thz"
        assert "issue" not in path.stem and "hardening" not in path.stem, path
    assert {p.name for p in TESTS.glob("test_*.py")} <= {"test_architecture.py", "test_docs.py", "test_packaging.py"}
    names = [p.name for p in TESTS.rglob("test_*.py")]
    assert len(names) == len(set(names)), "two test files share a name: pytest imports them as one module"
