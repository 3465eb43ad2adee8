"""Run directories: resolved config, versions and git commit beside the results; atomic writes."""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib.metadata
import json
import os
import platform
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

REPO_ROOT = Path(__file__).resolve().parent.parent


def in_checkout() -> bool:
    """True when the package runs from a source checkout (editable or dev install), not an installed wheel: the
    checkout has its pyproject.toml and conf/ beside the package (a stray conf/ in site-packages is not one)."""
    return (REPO_ROOT / "pyproject.toml").is_file() and (REPO_ROOT / "conf" / "train.yaml").is_file()


def conf_dir() -> Path:
    """The Hydra config dir: a checkout's top-level ``conf/`` (the files users edit), else the copy an installed
    wheel carries as ``ris_thz/conf`` (pyproject maps ``conf/`` there; one source, nothing to keep in sync). A
    plain directory, not an importlib.resources handle: wheels install unpacked and Hydra needs a path."""
    return REPO_ROOT / "conf" if in_checkout() else Path(__file__).resolve().parent / "conf"


@contextlib.contextmanager
def atomic_path(path: str | Path):
    """Yield a temporary path next to ``path``; on success it replaces ``path`` in one rename.

    A crash mid-write leaves the previous file intact (checkpoints, CSVs and JSON are never half-written).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_text_atomic(path: str | Path, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def write_json_atomic(path: str | Path, obj: Any) -> None:
    write_text_atomic(path, json.dumps(obj, indent=2, sort_keys=False, default=str) + "\n")


def write_csv(path: str | Path, fields: list[str], rows: list[dict]) -> None:
    """``rows`` as a CSV with the columns ``fields`` (other keys ignored), written atomically."""
    import csv

    with atomic_path(Path(path)) as tmp, open(tmp, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)


def git_commit() -> str:
    """The checkout's commit (with ``-dirty`` if it has uncommitted changes), or ``unknown``."""
    if not in_checkout():  # an installed wheel: a git repo around site-packages is not this code's commit
        return "unknown"
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=REPO_ROOT, capture_output=True, text=True, timeout=5, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=REPO_ROOT, capture_output=True, text=True, timeout=5,
        ).stdout.strip()
        return sha + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


# the installed distribution of a module whose name differs from it (for importlib.metadata)
_DISTRIBUTIONS = {"hydra": "hydra-core"}


def module_version(name: str) -> str:
    """``<name>.__version__``; a module not imported yet is not imported for it (wandb takes seconds): its
    installed distribution's version is read instead (the same string), the import only where there is none."""
    module = sys.modules.get(name)
    if module is None:
        try:
            return importlib.metadata.version(_DISTRIBUTIONS.get(name, name))
        except importlib.metadata.PackageNotFoundError:
            pass
        try:
            module = __import__(name)
        except ImportError:
            return "not installed"
    return getattr(module, "__version__", "unknown")


def versions() -> dict[str, str]:
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for name in ("torch", "torchrl", "tensordict", "hydra", "omegaconf", "numpy", "wandb"):
        out[name] = module_version(name)
    from . import __version__

    out["ris_thz"] = __version__
    return out


def prepare_run_dir(out_dir: str | Path, cfg: DictConfig | None = None) -> Path:
    """Create ``out_dir`` and store ``config.yaml`` (resolved) and ``run_info.json`` (versions, commit, argv).

    A dir that has a ``run_info.json`` already (a resumed run) keeps the original invocation and appends this
    one to its ``resumed`` list."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fresh = _take_overwrite(out)  # overwrite=true on a claimed dir: the previous run's files go first
    if cfg is not None:
        write_text_atomic(out / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))
    info = {"versions": versions(), "git_commit": git_commit(), "argv": list(sys.argv)}
    try:
        first = None if fresh else json.loads((out / "run_info.json").read_text())
    except (OSError, ValueError):
        first = None
    if isinstance(first, dict) and "argv" in first:
        first.setdefault("resumed", []).append(info)
        info = first
    write_json_atomic(out / "run_info.json", info)
    return out


def hydra_run_dir(default: str | Path = "runs/latest") -> Path:
    """Hydra's output dir for this job when running under @hydra.main, else ``default``."""
    try:
        from hydra.core.hydra_config import HydraConfig

        return Path(HydraConfig.get().runtime.output_dir)
    except (ValueError, ImportError):
        return Path(default)


def job_number(job_dir: str | Path) -> int:
    """The job number a multirun job dir's name starts with (``<num>_<overrides>``); sys.maxsize for another."""
    head = Path(job_dir).name.split("_", 1)[0]
    return int(head) if head.isdigit() else sys.maxsize


def multirun_job() -> tuple[Path, list[str]] | None:
    """(the sweep dir, this job's command-line overrides) of a Hydra multirun job; None for a single run or
    outside @hydra.main. The overrides are the job's own (a sweep's swept values included)."""
    try:
        from hydra.core.hydra_config import HydraConfig
        from hydra.types import RunMode

        hc = HydraConfig.get()
        if hc.mode != RunMode.MULTIRUN:
            return None
        return Path(str(hc.sweep.dir)), [str(o) for o in hc.overrides.task]
    except (ValueError, ImportError, AttributeError):
        return None


# ---- one run per dir: the refusal and the lock -------------------------------------------------------------
LOCK_NAME = ".lock"  # held (flock) by the process that owns the run dir, for the run's life; holds its PID
# what makes a dir "hold a run": a later run into it is refused unless overwrite=true (resume= continues it)
RUN_MARKERS = ("summary.json", "results.csv", "checkpoint.pt", "failed.json", "replay.pt", "metrics.csv",
               "run_info.json", "config.yaml")
# a figures dir (runs/figures/<date> by default) collects figures: what refuses it is another run's results or
# the dir of a figure it is asked to compute again
FIGURES_MARKERS = ("summary.json", "results.csv", "checkpoint.pt", "failed.json")
_PENDING_OVERWRITE: set[Path] = set()  # claimed with overwrite=true: prepare_run_dir clears the old run first
CURRENT_RUN: dict[str, Any] = {}  # {"dir": Path} of the run dir the CLI claimed (a crash is recorded there)


def held_run(out: Path, markers: tuple[str, ...] = (), run_markers: bool = True) -> str | None:
    """What a previous run left in ``out`` ("a finished run (summary.json)", ...), or None when it holds none:
    the :data:`RUN_MARKERS` (unless not ``run_markers``) and the names or glob patterns ``markers``."""
    out = Path(out)
    if not out.is_dir():
        return None
    found = [name for name in RUN_MARKERS if run_markers and (out / name).exists()]
    found += sorted({p.name for pattern in markers for p in out.glob(pattern)} - set(found))
    if not found:
        return None
    if "failed.json" in found:
        return "a failed or interrupted run (failed.json)"
    if "summary.json" in found:
        return "a finished run (summary.json)"
    if "checkpoint.pt" in found:
        return "an unfinished run (checkpoint.pt, no summary.json)"
    return f"a run's files ({', '.join(found[:3])})"


def _take_overwrite(out: Path) -> bool:
    """Remove the previous run's files from a dir claimed with overwrite=true (once); whether it did."""
    try:
        key = out.resolve()
    except OSError:
        return False
    if key not in _PENDING_OVERWRITE:
        return False
    _PENDING_OVERWRITE.discard(key)
    for name in (*RUN_MARKERS, "REPORT.md", "estimate.csv", "estimate.json"):
        (out / name).unlink(missing_ok=True)
    return True


def _process_start(pid: int) -> str | None:
    """The start time of process ``pid`` in clock ticks (Linux /proc), to tell a reused PID apart; else None."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return None


def pid_running(pid: int, start: str | None = None) -> bool:
    """Whether process ``pid`` (started at ``start``, if known) still runs on this machine."""
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it runs, as another user
        return True
    except (OverflowError, ValueError, TypeError):
        return False
    now = _process_start(int(pid))
    return start is None or now is None or now == start


class RunDirLock:
    """``<run dir>/.lock``: an exclusive ``flock`` (released by the kernel when its process dies, however it
    dies) on a file holding the owner's PID, host and start. Where the file system has no flock, the PID decides
    (a lock of a dead PID on this host is stale and taken over)."""

    def __init__(self, out_dir: str | Path):
        self.path = Path(out_dir) / LOCK_NAME
        self.fd: int | None = None

    @staticmethod
    def _read(fd: int) -> dict:
        try:
            os.lseek(fd, 0, os.SEEK_SET)
            data = json.loads(os.read(fd, 1 << 16).decode() or "{}")
            return data if isinstance(data, dict) else {}
        except (OSError, ValueError, UnicodeDecodeError):
            return {}

    def _busy(self, holder: dict) -> ValueError:
        who = f"pid {holder.get('pid', '?')}"
        if holder.get("host") and holder.get("host") != platform.node():
            who += f" on {holder['host']}"
        since = f" since {holder['started']}" if holder.get("started") else ""
        return ValueError(f"out_dir: {str(self.path.parent)!r} is in use by a running run ({who}{since}, lock "
                          f"{self.path}); wait for it to end or pick a new out_dir")

    def acquire(self) -> "RunDirLock":
        import fcntl

        for _ in range(10):
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = self._read(fd)
                os.close(fd)
                raise self._busy(holder) from None
            except OSError:  # no flock here (some network file systems): the PID in the file decides
                holder = self._read(fd)
                if holder.get("pid") not in (None, os.getpid()) and (
                        holder.get("host") not in (None, platform.node())
                        or pid_running(holder["pid"], holder.get("start"))):
                    os.close(fd)
                    raise self._busy(holder) from None
            try:  # the owner may have released (unlinked) the file we opened: lock the one at the path
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except OSError:
                same = False
            if not same:
                os.close(fd)
                continue
            stale = self._read(fd)
            if stale.get("pid") not in (None, os.getpid()):
                print(f"warning: out_dir: took over the stale lock {self.path} of pid {stale['pid']} (not running)",
                      file=sys.stderr)
            info = {"pid": os.getpid(), "host": platform.node(), "start": _process_start(os.getpid()),
                    "started": time.strftime("%Y-%m-%d %H:%M:%S"), "argv": list(sys.argv)}
            os.ftruncate(fd, 0)
            os.lseek(fd, 0, os.SEEK_SET)
            os.write(fd, (json.dumps(info) + "\n").encode())
            self.fd = fd
            return self
        raise ValueError(f"out_dir: could not lock {self.path} (another run keeps replacing it)")

    def release(self) -> None:
        if self.fd is None:
            return
        try:
            if os.fstat(self.fd).st_ino == os.stat(self.path).st_ino:
                os.unlink(self.path)
        except OSError:
            pass
        os.close(self.fd)
        self.fd = None


@contextlib.contextmanager
def claim_run_dir(out_dir: str | Path, *, overwrite: bool = False, resume: bool = False,
                  markers: tuple[str, ...] = (), run_markers: bool = True):
    """The CLI's hold on its run dir for the run's life: creates ``out_dir``, takes its :class:`RunDirLock`
    (a running run in it: ValueError naming ``out_dir``), and refuses a dir that holds another run
    (:func:`held_run`; ValueError naming ``out_dir``, ``resume=`` and ``overwrite=true``) unless ``overwrite``
    (then :func:`prepare_run_dir` removes that run's files) or ``resume`` (the run continues its own dir)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    lock = RunDirLock(out).acquire()
    CURRENT_RUN["dir"] = out
    key = out.resolve()
    try:
        held = None if resume else held_run(out, markers, run_markers)
        if held is not None:
            if not overwrite:
                resumable = (out / "checkpoint.pt").is_file() and not (out / "summary.json").is_file()
                hint = f"continue it with resume={out}, " if resumable else ""
                raise ValueError(f"out_dir: {str(out)!r} already holds {held}; {hint}pick a new out_dir, or pass "
                                 "overwrite=true to replace it")
            _PENDING_OVERWRITE.add(key)
        yield out
    finally:
        _PENDING_OVERWRITE.discard(key)
        lock.release()


# ---- signals: SIGINT / SIGTERM end a run with a checkpoint and one line --------------------------------------
class RunInterrupted(BaseException):
    """SIGINT / SIGTERM: the run stopped (a training run at the end of a step, checkpointed). Exit 128 + signal
    (130 / 143). A BaseException, so no ``except Exception`` on the way swallows it."""

    def __init__(self, signum: int, message: str = ""):
        super().__init__(message)
        self.signum = int(signum)

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


def signal_name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


class StopSignals:
    """SIGINT / SIGTERM handlers of a CLI run (:func:`clean_errors` installs them in the main thread). Outside a
    training loop a signal raises :class:`RunInterrupted` at once; inside (:meth:`deferring`) it only sets
    ``requested`` and the trainer stops at the end of its step (``ris_thz.training.ddpg.end_of_step``), then
    the run checkpoints and raises it. The same signal again within :data:`DUPLICATE_S` is one signal (the
    terminal's process group and a multirun parent's forward both deliver it)."""

    DUPLICATE_S = 1.0

    def __init__(self):
        self.requested: int | None = None
        self.deferred = False
        self._last = float("-inf")

    def _handle(self, signum, frame) -> None:
        now = time.monotonic()
        if now - self._last < self.DUPLICATE_S:
            return
        self._last = now
        if self.deferred and self.requested is None:
            self.requested = signum
            return
        raise RunInterrupted(signum)

    @contextlib.contextmanager
    def installed(self):
        if threading.current_thread() is not threading.main_thread():
            yield self
            return
        self.requested, self.deferred, self._last = None, False, float("-inf")
        previous = {s: signal.signal(s, self._handle) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield self
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler if handler is not None else signal.SIG_DFL)

    @contextlib.contextmanager
    def deferring(self):
        self.deferred = True
        try:
            yield self
        finally:
            self.deferred = False


STOP = StopSignals()


EXIT_BAD_INPUT = 2  # a rejected input: config, override, checkpoint, file system (nothing was run)
EXIT_DIVERGED = 3  # the run started and stopped on a non-finite loss / reward / gradient (failed.json)
FAILED_NAME = "failed.json"  # in the run dir of a run that stopped on a non-finite quantity


class TrainingDiverged(RuntimeError):
    """A non-finite loss, reward, gradient or parameter: the run stops without checkpointing that state.

    The message is one line (step, quantities, the checkpoint kept, the failure record); :func:`clean_errors`
    prints it as ``error: ...`` and exits with code 3. ``record`` is what ``<run dir>/failed.json`` holds."""

    def __init__(self, message: str, record: dict):
        super().__init__(message)
        self.record = record

EXIT_SWEEP_FAILED = 4  # a multirun finished, but at least one job did not (see its sweep_summary.csv)
EXIT_CRASHED = 1  # an exception that is no bad input (a bug): failed.json holds its traceback
EXIT_SIGINT, EXIT_SIGTERM = 128 + signal.SIGINT, 128 + signal.SIGTERM  # 130 / 143: stopped by a signal
_STATUS_BY_EXIT = {EXIT_BAD_INPUT: "rejected", EXIT_DIVERGED: "diverged", EXIT_SIGINT: "interrupted",
                   EXIT_SIGTERM: "interrupted"}  # anything else: "crashed"
LAST_SWEEP: dict[str, Any] = {}  # set by ris_thz.sweep.SweepSummary after a multirun: {failed, path}


def record_failed_job(job_dir: Path | None, err: BaseException | None, exit_code: int, line: str,
                      **extra: Any) -> Path | None:
    """A job's ``failed.json`` (a multirun job's, or a single run's that crashed or was interrupted): status,
    exit code, the one-line error, a crash's exception and traceback, ``extra`` (signal, step). A diverged
    run's own record (the guard's: step and quantities) is kept and completed. The path, or None when the dir
    could not take it."""
    if job_dir is None or not Path(job_dir).is_dir():
        return None
    import traceback

    path = Path(job_dir) / FAILED_NAME
    try:
        record = json.loads(path.read_text()) if exit_code == EXIT_DIVERGED and path.is_file() else {}
    except (OSError, ValueError):
        record = {}
    record.update(status=_STATUS_BY_EXIT.get(exit_code, "crashed"), exit_code=exit_code, error=line, **extra)
    if exit_code not in _STATUS_BY_EXIT and err is not None:
        record["exception"] = type(err).__name__
        record["traceback"] = "".join(traceback.format_exception(type(err), err, err.__traceback__))
    try:
        write_json_atomic(path, record)
    except OSError:  # the job dir itself is what failed: the line on stderr is all there is
        return None
    return path


_EPHEMERAL = {".hydra", "config.yaml", "run_info.json", LOCK_NAME}  # what a run writes before it does any work


def _hydra_job() -> tuple[Path | None, str | None, bool]:
    """(Hydra's output dir, job name, multirun?) of this job; (None, None, False) outside @hydra.main."""
    try:
        from hydra.core.hydra_config import HydraConfig
        from hydra.types import RunMode

        hc = HydraConfig.get()
        return Path(hc.runtime.output_dir), str(hc.job.name), hc.mode == RunMode.MULTIRUN
    except (ValueError, ImportError, AttributeError):
        return None, None, False


def _listing(path: Path) -> set[str] | None:
    try:
        return set(os.listdir(path)) if path.is_dir() else None
    except OSError:
        return None


def _only_setup_files(path: Path, names: set[str], job: str | None) -> bool:
    """Whether ``names`` in ``path`` are only what a run writes before any work (no results, no checkpoint)."""
    for name in names:
        if name in _EPHEMERAL or (job and name == f"{job}.log"):
            continue
        if name == "metrics.csv":  # the header only
            try:
                with open(path / name) as f:
                    if sum(1 for _ in f) <= 1:
                        continue
            except OSError:
                pass
        return False
    return True


class _RejectedRunCleanup:
    """Snapshot of the dirs a job may write (Hydra's output dir, ``out_dir``); on a rejected input, removes what
    the job wrote there before doing any work (config.yaml, run_info.json, an empty metrics.csv, Hydra's
    ``.hydra`` and job log), and the dir itself when the job created it. Never in a multirun (the sweep keeps a
    record of every job); a dir with results or a checkpoint (a ``resume`` dir) is never touched."""

    def __init__(self, cfg):
        self.dirs: list[tuple[Path, set[str] | None]] = []
        hydra_dir, self.job, multirun = _hydra_job()
        self.enabled = not multirun
        if not self.enabled:
            return
        candidates = [hydra_dir, _get(cfg, "out_dir")]
        seen = set()
        for d in candidates:
            if not d:
                continue
            d = Path(d)
            if d.resolve() in seen:
                continue
            seen.add(d.resolve())
            before = _listing(d)
            if d == hydra_dir and before is not None and _only_setup_files(d, before, self.job):
                before = None  # Hydra made it for this job just now
            self.dirs.append((d, before))

    def __call__(self) -> None:
        if not self.enabled:
            return
        import shutil

        for d, before in self.dirs:
            now = _listing(d)
            if now is None:
                continue
            new = now - (before or set())
            if not _only_setup_files(d, new, self.job):
                continue
            try:
                if before is None:
                    shutil.rmtree(d)
                else:
                    for name in new:
                        target = d / name
                        shutil.rmtree(target) if target.is_dir() else target.unlink()
            except OSError:
                pass


def _get(cfg, key: str):
    try:
        return cfg.get(key) if hasattr(cfg, "get") else None
    except Exception:  # noqa: BLE001
        return None


def os_error_line(err: OSError) -> str:
    """``<path>: <reason>`` of a file-system error (PermissionError, NotADirectoryError, disk full, ...)."""
    where = err.filename if err.filename is not None else "file system"
    reason = err.strerror or str(err) or type(err).__name__
    return f"{where}: {reason} ({type(err).__name__})"


def _path_within(a: str | Path, b: str | Path) -> bool:
    """Whether path ``a`` is ``b`` or inside it (component-wise)."""
    try:
        return Path(os.path.abspath(a)).is_relative_to(os.path.abspath(b))
    except (TypeError, ValueError):
        return False


def _run_dir_of(cfg, job_dir: Path | None) -> Path | None:
    """Where a failure record goes: the dir the CLI claimed, else ``out_dir`` or Hydra's job dir if it exists."""
    for d in (CURRENT_RUN.get("dir"), _get(cfg, "out_dir"), job_dir):
        if d and Path(d).is_dir():
            return Path(d)
    return None


_FULL_ERROR = {"requested": False}  # HYDRA_FULL_ERROR=1 given by the user: a crash also shows its traceback
_FORKED_CHILD = {"active": False}  # this process is a multirun job forked by :func:`_forked_job`


def clean_errors(fn: Callable) -> Callable:
    """CLI guard: a ValueError becomes one line ``error: ...`` on stderr and exit code 2, no traceback, and the
    rejected run leaves no run dir behind; a file-system error likewise; a diverged run (non-finite loss,
    reward or gradient) one line and exit code 3, its dir, last good checkpoint and ``failed.json`` kept; any
    other exception (a crash) ``failed.json`` (status ``crashed``, the exception, its traceback), one line and
    exit code 1; SIGINT / SIGTERM (:class:`StopSignals`) one line ``interrupted: ...``, ``failed.json`` (status
    ``interrupted``) and exit code 130 / 143. In a Hydra multirun every job runs in a forked child process
    (``RIS_THZ_FORK_JOBS=0``: in this one), so a job that segfaults or is killed is recorded as ``crashed`` with
    its signal and the launcher runs the next one; every error is recorded in the job's ``failed.json``
    (:func:`record_failed_job`); an interrupted sweep writes its ``sweep_summary.csv`` and stops."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        cfg = args[0] if args else kwargs.get("cfg")
        job_dir, _, multirun = _hydra_job()
        if multirun and not _FORKED_CHILD["active"] and hasattr(os, "fork") \
                and os.environ.get("RIS_THZ_FORK_JOBS", "1") != "0":
            return _forked_job(lambda: _guarded(fn, args, kwargs, cfg, job_dir, multirun), job_dir)
        return _guarded(fn, args, kwargs, cfg, job_dir, multirun)

    return wrapper


def _guarded(fn: Callable, args, kwargs, cfg, job_dir: Path | None, multirun: bool):
    cleanup = _RejectedRunCleanup(cfg)
    CURRENT_RUN.clear()
    try:
        with STOP.installed():
            return fn(*args, **kwargs)
    except ValueError as err:
        cleanup()
        code, line, caught = EXIT_BAD_INPUT, one_line(str(err)), err
    except OSError as err:
        cleanup()
        out = _get(cfg, "out_dir")
        inside = bool(out) and err.filename is not None and (
            _path_within(err.filename, out) or _path_within(out, err.filename))  # in it, or making its parents
        line = os_error_line(err)
        code, line, caught = EXIT_BAD_INPUT, f"{'out_dir: ' if inside else ''}{line}", err
    except (RunInterrupted, KeyboardInterrupt) as err:
        signum = err.signum if isinstance(err, RunInterrupted) else signal.SIGINT
        code = 128 + signum
        run_dir = _run_dir_of(cfg, job_dir)
        line = str(err) if isinstance(err, RunInterrupted) and str(err) else _interrupted_line(signum, run_dir)
        print(f"interrupted: {line}", file=sys.stderr)
        record_failed_job(run_dir, None, code, line, signal=signal_name(signum))
        if multirun and not _FORKED_CHILD["active"]:
            _stop_sweep(code)
        raise SystemExit(code) from None
    except TrainingDiverged as err:
        code, line, caught = EXIT_DIVERGED, str(err), err
    except Exception as err:  # noqa: BLE001  (a bug: recorded with its traceback; in a sweep the other jobs run)
        run_dir = job_dir if multirun else _run_dir_of(cfg, job_dir)
        line = f"{type(err).__name__}: {one_line(str(err))}"
        path = record_failed_job(run_dir, err, EXIT_CRASHED, line)
        where = f" (crashed; traceback in {path})" if path is not None else " (crashed)"
        print(f"error: {line}{where}", file=sys.stderr)
        if multirun:
            return None
        if _FULL_ERROR["requested"]:
            raise
        raise SystemExit(EXIT_CRASHED) from None
    print(f"error: {line}", file=sys.stderr)
    if multirun:  # the job is recorded as failed in its dir and the launcher goes on with the next one
        record_failed_job(job_dir, caught, code, line)
        return None
    raise SystemExit(code)


def _interrupted_line(signum: int, run_dir: Path | None) -> str:
    name = signal_name(signum)
    if run_dir is not None and (run_dir / "checkpoint.pt").is_file():
        return (f"{name}: the last checkpoint.pt in {run_dir} is complete; continue with resume={run_dir}")
    return f"{name}: stopped; the files on disk are complete (every write is atomic)"


_SIGNAL_CAUSES = {signal.SIGSEGV: "segmentation fault", signal.SIGKILL: "killed: out of memory (the kernel's OOM "
                  "killer sends SIGKILL) or by a user", signal.SIGABRT: "aborted", signal.SIGBUS: "bus error",
                  signal.SIGFPE: "floating-point exception", signal.SIGILL: "illegal instruction"}


def _forked_job(call: Callable[[], Any], job_dir: Path | None):
    """Run one multirun job in a forked child and wait: a child that dies of a signal (segfault, OOM kill) is
    recorded as ``crashed`` in ``<job dir>/failed.json`` and the sweep goes on; SIGINT / SIGTERM to this process
    are forwarded, the child checkpoints and exits 130 / 143, and the sweep stops with its summary."""
    import logging

    import pickle

    sys.stdout.flush()
    sys.stderr.flush()
    # the job's return value (a sweeper's objective) comes back in a file: a pipe could block either side
    fd, result_file = tempfile.mkstemp(prefix=".ris_thz_job_", suffix=".pkl")
    os.close(fd)
    pid = os.fork()
    if pid == 0:  # the job
        code = 0
        try:
            _FORKED_CHILD["active"] = True
            Path(result_file).write_bytes(pickle.dumps(call()))
        except SystemExit as exit_:
            code = exit_.code if isinstance(exit_.code, int) else (0 if exit_.code is None else 1)
        except BaseException:  # noqa: BLE001
            import traceback

            traceback.print_exc()
            code = EXIT_CRASHED
        finally:
            try:  # the job's own exit, not the parent's atexit handlers: multiprocessing's finalizers (named
                # semaphores a spawn context registered), the log handlers, the streams
                from multiprocessing.util import _exit_function

                _exit_function()
                logging.shutdown()
                sys.stdout.flush()
                sys.stderr.flush()
            finally:
                os._exit(code)
    forwarded: list[int] = []

    def forward(signum, frame):
        forwarded.append(signum)
        try:
            os.kill(pid, signum)
        except ProcessLookupError:
            pass

    main = threading.current_thread() is threading.main_thread()
    previous = {s: signal.signal(s, forward) for s in (signal.SIGINT, signal.SIGTERM)} if main else {}
    try:
        _, status = os.waitpid(pid, 0)
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)
        try:
            returned = Path(result_file).read_bytes()
        except OSError:
            returned = b""
        Path(result_file).unlink(missing_ok=True)
    failed = job_dir is not None and (Path(job_dir) / FAILED_NAME).is_file()
    if os.WIFSIGNALED(status):
        signum = os.WTERMSIG(status)
        name = signal_name(signum)
        line = f"the job was killed by {name} ({_SIGNAL_CAUSES.get(signum, 'a signal')})"
        path = record_failed_job(job_dir, None, -signum, line, signal=name)
        print(f"error: {line}; recorded in {path}; the sweep goes on", file=sys.stderr)
        if signum in (signal.SIGINT, signal.SIGTERM) or forwarded:
            _stop_sweep(128 + (forwarded[0] if forwarded else signum))
        return None
    code = os.WEXITSTATUS(status)
    if forwarded or code in (EXIT_SIGINT, EXIT_SIGTERM):
        if not failed:
            record_failed_job(job_dir, None, code if code else 128 + forwarded[0], "interrupted")
        _stop_sweep(code if code in (EXIT_SIGINT, EXIT_SIGTERM) else 128 + forwarded[0])
    if code != 0 and not failed:
        record_failed_job(job_dir, None, code, f"the job exited with code {code}")
    if code != 0 or failed or not returned:
        return None  # a failed job has no score: recorded in its dir, and the sweep goes on
    return pickle.loads(returned)  # the child's own return value (plain data: train's float)


# ris_thz.sweep registers its write_sweep_summary here on import (a utility imports no higher layer)
SWEEP_SUMMARY_WRITER: Callable[[Path], dict] | None = None


def _stop_sweep(code: int) -> None:
    """An interrupted multirun: ``sweep_summary.csv`` of the jobs so far (the interrupted one marked), then
    exit ``code``."""
    try:
        from hydra.core.hydra_config import HydraConfig

        if SWEEP_SUMMARY_WRITER is None:
            raise RuntimeError("no sweep summary writer registered (ris_thz.sweep not imported)")
        result = SWEEP_SUMMARY_WRITER(Path(str(HydraConfig.get().sweep.dir)))
        counts = ", ".join(f"{n} {status}" for status, n in sorted(result["counts"].items()))
        print(f"sweep: interrupted after {len(result['rows'])} jobs ({counts}) -> {result['path']}", file=sys.stderr)
    except Exception as err:  # noqa: BLE001
        print(f"warning: sweep summary not written: {err}", file=sys.stderr)
    raise SystemExit(code)


def safe_print(text: str, file=None) -> None:
    """``print`` that never fails a finished run: characters the stream cannot encode (``PYTHONIOENCODING=ascii``,
    a C locale) are replaced."""
    stream = file if file is not None else sys.stdout
    try:
        print(text, file=stream)
    except UnicodeEncodeError:
        encoding = getattr(stream, "encoding", None) or "ascii"
        print(str(text).encode(encoding, errors="replace").decode(encoding, errors="replace"), file=stream)


def one_line(text: str) -> str:
    return " ".join(part.strip() for part in str(text).strip().splitlines() if part.strip())


# ---- Hydra's own errors ------------------------------------------------------------------------------------
_OMEGACONF_TYPES = {"Integer": "an integer", "Float": "a number", "Boolean": "true or false", "String": "a string"}
# the Hydra plugins behind config options this project names, and the extra that installs each
PLUGIN_EXTRAS = {"hydra/sweeper/optuna": "hpo", "hydra/launcher/ray": "ray", "hydra/launcher/joblib": "launchers",
                 "hydra/launcher/submitit_local": "launchers", "hydra/launcher/submitit_slurm": "launchers"}


def _unknown_key_line(key: str, text: str, known_keys: Callable[[str], list[str]] | None) -> str:
    import difflib

    parent, _, leaf = key.rpartition(".")
    known = known_keys(parent) if known_keys is not None else []
    append = re.search(r"use (\+.+)$", text, flags=re.MULTILINE)
    add = f" (to add a new key: {append.group(1).strip()})" if append else ""
    if leaf in known:  # a key of another agent / network schema than the selected preset's
        return f"{key}: not a key of the selected {parent} preset{add}"
    close = difflib.get_close_matches(leaf, known, n=3)
    hint = f"; did you mean {' or '.join(repr(f'{parent}.{c}' if parent else c) for c in close)}?" if close else ""
    return f"{key}: unknown key{hint}{add}"


def hydra_error_line(err: BaseException, known_keys: Callable[[str], list[str]] | None = None) -> str | None:
    """One line ``<key>: <what>`` for an error of Hydra's composition (bad override value, unknown key, unknown
    group option, unparsable override, unresolvable interpolation); None for anything else. ``known_keys(parent)``
    (the keys a node accepts) feeds the "did you mean" hint."""
    from hydra.errors import HydraException, MissingConfigException, OverrideParseException
    from omegaconf.errors import ConfigAttributeError, ConfigKeyError, OmegaConfBaseException

    if isinstance(err, MissingConfigException):
        group, _, name = str(err.missing_cfg_file or "").rpartition("/")
        options = [str(o) for o in err.options or [] if not str(o).endswith("_schema")]  # not the ConfigStore's
        extra = PLUGIN_EXTRAS.get(f"{group}/{name}")
        hint = f" (a Hydra plugin: pip install 'ris_thz[{extra}]')" if extra else ""
        if group and options:
            return f"{group}: no option {name!r}; available: {', '.join(options)}{hint}"
        return one_line(str(err)) + hint
    if isinstance(err, OverrideParseException):
        return f"{err.override}: cannot parse this override ({one_line(err.message)})"
    cause = err.__cause__ if isinstance(err, HydraException) else err
    if isinstance(cause, OmegaConfBaseException):
        key = str(getattr(cause, "full_key", "") or getattr(cause, "key", "") or "config")
        msg = str(getattr(cause, "msg", "") or cause).splitlines()[0]
        if isinstance(cause, (ConfigAttributeError, ConfigKeyError)) and "not in" in msg:
            return _unknown_key_line(key, str(err), known_keys)
        converted = re.match(r"Value '(.*?)' (?:of type '\w+' )?could not be converted to (\w+)", msg)
        if converted:
            wanted = _OMEGACONF_TYPES.get(converted.group(2), converted.group(2))
            return f"{key}: expected {wanted}, got {converted.group(1)!r}"
        return f"{key}: {msg}"
    if isinstance(err, HydraException):
        return one_line(str(err))
    return None


def hydra_cli(main: Callable[[], Any], known_keys: Callable[[str], list[str]] | None = None) -> Callable[[], Any]:
    """Console entry over a ``@hydra.main`` function: Hydra's own errors (``users=2.5``, ``userz=4``, an unknown
    group option) as one line ``error: <key>: ...`` with exit code 2, like the app's own errors; a file-system
    error likewise. ``HYDRA_FULL_ERROR=1`` keeps Hydra's full trace. ``known_keys``: see
    :func:`hydra_error_line`."""

    @functools.wraps(main)
    def wrapper():
        previous = os.environ.get("HYDRA_FULL_ERROR")
        _FULL_ERROR["requested"] = previous == "1"
        if previous == "1":
            return _sweep_exit(main())
        os.environ["HYDRA_FULL_ERROR"] = "1"  # Hydra then raises instead of printing a trace and exiting 1
        try:
            result = main()
        except Exception as err:
            line = hydra_error_line(err, known_keys)  # before OSError: Hydra's MissingConfigException is an IOError
            if line is None and isinstance(err, OSError):
                line = os_error_line(err)
            if line is None and isinstance(err, ValueError) and _raised_by_hydra(err):  # a usage error, e.g.
                line = f"command line: {one_line(str(err))}"  # -m with --cfg: "Only one of --run, --multirun ..."
            if line is None:
                raise
            print(f"error: {line}", file=sys.stderr)
            raise SystemExit(EXIT_BAD_INPUT) from None
        finally:
            if previous is None:
                os.environ.pop("HYDRA_FULL_ERROR", None)
            else:
                os.environ["HYDRA_FULL_ERROR"] = previous
        return _sweep_exit(result)

    return wrapper


def _raised_by_hydra(err: BaseException) -> bool:
    """Whether ``err`` was raised inside Hydra's own code (its innermost frame is in the hydra package)."""
    tb = err.__traceback__
    while tb is not None and tb.tb_next is not None:
        tb = tb.tb_next
    return tb is not None and f"{os.sep}hydra{os.sep}" in tb.tb_frame.f_code.co_filename


def _sweep_exit(result):
    """``result``, or exit code :data:`EXIT_SWEEP_FAILED` after a multirun whose summary lists failed jobs."""
    if LAST_SWEEP.get("failed"):
        raise SystemExit(EXIT_SWEEP_FAILED)
    return result


RUN_DIR_NAME_MAX = 160  # characters of the overrides in a run dir's name (file systems allow 255 per name)


def run_dir_suffix(text: str, sep: str = "_") -> str:
    """``_<overrides>`` for Hydra's run dir name ('' without overrides); a long override list is cut to
    ``RUN_DIR_NAME_MAX`` characters plus a hash of the whole list, so the name stays unique and legal."""
    if not text:
        return ""
    if len(text) > RUN_DIR_NAME_MAX:
        text = f"{text[:RUN_DIR_NAME_MAX - 9]}~{hashlib.sha1(text.encode()).hexdigest()[:8]}"
    return f"{sep}{text}"
