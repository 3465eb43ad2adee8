"""Running an app the way a user does, for the tests: in this process through its ``main()``, on one composition
through the app function, or as a real subprocess; and the one-line error check every CLI test uses."""

from __future__ import annotations

import contextlib
import importlib
import io
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
TRAIN_BASE = ["budget=smoke", "budget.num_threads=1"]
EVALUATE_BASE = ["num_channels=2", "schemes=[zf_wf]"]


def _reset_hydra() -> None:
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.hydra_config import HydraConfig

    GlobalHydra.instance().clear()
    HydraConfig.instance().cfg = None


def cli_inprocess(module: str, *args: str, hydra_dir: Path) -> tuple[int, str]:
    """(exit code, stderr) of ``python -m <module> <args>`` run through its ``main()`` in this process."""
    mod = importlib.import_module(module)
    argv = sys.argv
    sys.argv = [module, *args, f"hydra.run.dir={hydra_dir}"]
    err = io.StringIO()
    code = 0
    _reset_hydra()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            mod.main()
    except SystemExit as exit_:
        code = exit_.code if isinstance(exit_.code, int) else 1
    finally:
        sys.argv = argv
        _reset_hydra()
    return code, err.getvalue()


def cli_composed(module: str, *args: str) -> tuple[int, str] | None:
    """(exit code, stderr) of the app function under ``clean_errors`` on one composition of ``args``; None when
    Hydra rejects the composition (then only ``main()`` shows the CLI's answer)."""
    from hydra import compose, initialize_config_dir

    from ris_thz.config import CONF_DIR

    mod = importlib.import_module(module)
    _reset_hydra()
    try:
        with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
            cfg = compose(module.rsplit(".", 1)[-1], overrides=list(args))
    except Exception:  # noqa: BLE001  (Hydra's own error)
        return None
    finally:
        _reset_hydra()
    err = io.StringIO()
    code = 0
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            mod.hydra_main.__wrapped__(cfg)
    except SystemExit as exit_:
        code = exit_.code if isinstance(exit_.code, int) else 1
    return code, err.getvalue()


def cli_subprocess(module: str, *args: str, tmp: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    full_env = {k: v for k, v in os.environ.items() if k != "HYDRA_FULL_ERROR"}
    full_env.update({"WANDB_MODE": "disabled", **(env or {})})
    return subprocess.run([sys.executable, "-m", module, *args, f"hydra.run.dir={tmp / 'hydra'}"],
                          capture_output=True, text=True, timeout=300, env=full_env,
                          cwd=REPO)


def error_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.startswith("error:")]


def assert_one_line_error(code: int, stderr: str, key: str, fragment: str = "") -> str:
    assert code == 2, stderr
    assert "Traceback" not in stderr, stderr
    errors = error_lines(stderr)
    assert len(errors) == 1, stderr
    assert errors[0].startswith(f"error: {key}") and errors[0][len(f"error: {key}")] in ":= ", errors[0]
    assert fragment in errors[0], errors[0]
    return errors[0]
