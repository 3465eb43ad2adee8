"""The wheel carries the Hydra configs: pyproject maps the top-level ``conf/`` (the one copy users edit) into the
package as ``ris_thz/conf``, and ``ris_thz.rundir.conf_dir`` finds the checkout's copy first, the packaged one in
an installed wheel. ``.ci/run`` installs the wheel in a fresh venv and runs train / evaluate outside the checkout;
here: the packaging config covers every package and every conf/ file, and (slow) a wheel built from a copy of
the sources holds them."""

from __future__ import annotations

import fnmatch
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib")  # Python >= 3.11

REPO = Path(__file__).resolve().parent.parent
CONF = REPO / "conf"


def _setuptools() -> dict:
    return tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]


def _code_packages() -> set[str]:
    return {".".join(p.parent.relative_to(REPO).parts) for p in (REPO / "ris_thz").rglob("__init__.py")}


def _conf_packages() -> set[str]:
    return {".".join(("ris_thz", "conf", *d.relative_to(CONF).parts)) for d in [CONF, *CONF.rglob("*")] if d.is_dir()}


def _conf_files() -> list[Path]:
    return sorted(p for p in CONF.rglob("*") if p.is_file())


def test_the_packages_list_is_the_code_and_conf_trees():
    """packages.find cannot see a mapped dir, so pyproject lists the packages: a new subpackage of ris_thz or a
    new conf/ group must be added there (else the wheel lacks it)."""
    listed = set(_setuptools()["packages"])
    assert listed == _code_packages() | _conf_packages(), "update [tool.setuptools] packages in pyproject.toml"
    assert _setuptools()["package-dir"] == {"ris_thz.conf": "conf"}


def test_package_data_covers_every_conf_file():
    data = _setuptools()["package-data"]
    globs = [*data.get("*", [])]
    missing = []
    for path in _conf_files():
        package = ".".join(("ris_thz", "conf", *path.parent.relative_to(CONF).parts))
        if not any(fnmatch.fnmatch(path.name, g) for g in [*globs, *data.get(package, [])]):
            missing.append(str(path.relative_to(REPO)))
    assert _conf_files() and not missing, f"not in the wheel's package-data: {missing}"


def test_a_checkout_uses_its_own_conf():
    from ris_thz.config import CONF_DIR
    from ris_thz.rundir import in_checkout

    assert in_checkout() and Path(CONF_DIR) == CONF


def _can_build_offline() -> bool:
    try:
        import setuptools
    except ImportError:
        return False
    major, minor = (int(x) for x in setuptools.__version__.split(".")[:2])
    return (major, minor) >= (70, 1)  # bdist_wheel built in: no `wheel` package, no build isolation (offline)


@pytest.mark.slow
@pytest.mark.skipif(not _can_build_offline(), reason="needs setuptools >= 70.1 in this environment")
def test_the_built_wheel_holds_every_conf_file(tmp_path):
    src = tmp_path / "src"  # a copy: pip builds in the source tree (build/, *.egg-info), keep the checkout clean
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(REPO / name, src / name)
    for name in ("conf", "ris_thz"):
        shutil.copytree(REPO / name, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    out = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
                          "-w", str(tmp_path / "dist"), str(src)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    (wheel,) = (tmp_path / "dist").glob("ris_thz-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    expected = {"ris_thz/conf/" + p.relative_to(CONF).as_posix() for p in _conf_files()}
    assert expected <= names, sorted(expected - names)
    assert not any(n.startswith("conf/") for n in names)  # inside the package, not a top-level `conf`
    code = {p.relative_to(REPO).as_posix() for p in (REPO / "ris_thz").rglob("*.py")}
    assert code <= names, sorted(code - names)
