"""Where a study lives (SQLite, a journal file or a database URL) and the workers' heartbeats."""

from __future__ import annotations

import os
import threading
import time
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import optuna

from agents.learning.sweep.config import SweepError

#: a heartbeat every this many seconds on a database URL (assumed: a few per trial of minutes)
HEARTBEAT_INTERVAL_S = 60
#: a trial without a heartbeat for this long is failed and queued again (assumed: 3 missed beats)
GRACE_PERIOD_S = 180
STORAGE_SUFFIXES = {".db": "sqlite", ".sqlite": "sqlite", ".sqlite3": "sqlite",
                    ".log": "journal", ".jsonl": "journal"}  # fmt: skip


@dataclass(frozen=True)
class StorageSpec:
    """Where the study lives.

    :param kind: ``"sqlite"``, ``"journal"`` or ``"url"`` (any other database URL).
    :param target: the SQLite or database URL, or the journal file's path.
    """

    kind: str
    target: str

    @property
    def shown(self) -> str:
        """The target with any password masked (for messages and logs)."""
        if self.kind != "url":
            return self.target
        try:
            from sqlalchemy.engine import make_url

            return make_url(self.target).render_as_string(hide_password=True)
        except Exception:  # a malformed URL: shown as given, it carries no parsed password
            return self.target


def parse_storage(text: str | None, log_folder: str | os.PathLike[str], study: str) -> StorageSpec:
    """``--storage`` as a :class:`StorageSpec`.

    :param text: a ``.db``/``.sqlite`` path (SQLite), a ``.log``/``.jsonl`` path (journal file),
        a database URL (``postgresql://user:pass@host/db``), or ``None``:
        ``<log_folder>/<study>.db``.
    :raises SweepError: anything else, or a URL SQLAlchemy cannot parse.
    """
    if text is None:
        text = str(Path(log_folder) / f"{study}.db")
    if not text.strip():
        raise SweepError("--storage is empty; give a .db or .log path or a database URL")
    if "://" in text:
        from sqlalchemy.engine import make_url
        from sqlalchemy.exc import ArgumentError

        try:
            url = make_url(text)
        except (ArgumentError, ValueError) as exc:
            raise SweepError(f"--storage {text!r} is not a database URL: {exc}") from None
        if url.get_backend_name() == "sqlite" and url.database in (None, "", ":memory:"):
            raise SweepError(f"--storage {text!r}: an in-memory SQLite database cannot be shared "
                             "by workers; give a file (sqlite:///path.db)")  # fmt: skip
        return StorageSpec("url", text)
    kind = STORAGE_SUFFIXES.get(Path(text).suffix.lower())
    if kind is None:
        raise SweepError(
            f"--storage {text!r}: expected a path ending {', '.join(STORAGE_SUFFIXES)} or a "
            "database URL such as postgresql://user:pass@host/db"
        )
    path = Path(text).expanduser().resolve()
    return StorageSpec(kind, f"sqlite:///{path}" if kind == "sqlite" else str(path))


def open_storage(spec: StorageSpec, attempts: int = 5) -> optuna.storages.BaseStorage:
    """:func:`open_storage_once`, tried again (after 0.5 s, 1 s, ...) when the database was being
    set up by another worker at the same moment (two workers creating one SQLite file's tables
    collide on its schema version)."""
    for attempt in range(1, attempts + 1):
        try:
            return open_storage_once(spec)
        except _Collision as exc:
            if attempt == attempts:
                raise SweepError(f"--storage {spec.shown!r}: cannot open it: {exc}") from None
            time.sleep(0.5 * attempt)
    raise AssertionError("unreachable")  # pragma: no cover


class _Collision(Exception):
    """Two workers set up one database at once: worth another try."""


def open_storage_once(spec: StorageSpec) -> optuna.storages.BaseStorage:
    """The Optuna storage of ``spec``: an ``RDBStorage`` (SQLite or URL, with a heartbeat and the
    retry of trials whose worker died) or a ``JournalStorage`` on a file.

    :raises SweepError: the storage cannot be opened (unreachable server, missing driver, a
        folder that cannot be made, a file that is not a study database).
    """
    try:
        if spec.kind == "journal":
            from optuna.storages.journal import JournalFileBackend, JournalStorage

            Path(spec.target).parent.mkdir(parents=True, exist_ok=True)
            return JournalStorage(JournalFileBackend(spec.target))
        engine_kwargs: dict[str, Any] = {}
        if spec.kind == "sqlite":
            Path(spec.target.removeprefix("sqlite:///")).parent.mkdir(parents=True, exist_ok=True)
            # workers wait for each other's write lock instead of failing at once (s, assumed)
            engine_kwargs = {"connect_args": {"timeout": 60}}
        else:
            engine_kwargs = {"pool_pre_ping": True}
        with experimental_ok():
            return optuna.storages.RDBStorage(
                spec.target, engine_kwargs=engine_kwargs, heartbeat_interval=HEARTBEAT_INTERVAL_S,
                grace_period=GRACE_PERIOD_S,
                heartbeat_stale_trial_callback=optuna.storages.RetryHeartbeatStaleTrialCallback(
                    max_retry=3),
            )  # fmt: skip
    except Exception as exc:  # SQLAlchemy, a driver or the OS: all mean the same to the user
        if _is_collision(exc):
            raise _Collision(str(exc).splitlines()[0]) from None
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if isinstance(exc, ModuleNotFoundError):
            reason = f"its database driver is missing ({exc.name}: pip install it)"
        raise SweepError(f"--storage {spec.shown!r}: cannot open it: {reason}") from None


@contextmanager
def experimental_ok() -> Iterator[None]:
    """Optuna marks the heartbeat and its retry experimental (since 2.8): used knowingly, so its
    warning is not shown to every worker."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
        yield


def _is_collision(exc: Exception) -> bool:
    """An error of two workers creating one database's tables at once."""
    from sqlalchemy.exc import IntegrityError, OperationalError

    text = str(exc).lower()
    return isinstance(exc, IntegrityError) or (
        isinstance(exc, OperationalError) and ("already exists" in text or "locked" in text)
    )



@contextmanager
def heartbeat(storage: optuna.storages.BaseStorage, trial_id: int) -> Iterator[None]:
    """Record the trial's heartbeat every interval while inside (RDB storages with one), so that
    other workers can tell a dead worker's trial from a running one."""
    interval = getattr(storage, "get_heartbeat_interval", lambda: None)()
    if not interval:
        yield
        return
    stop = threading.Event()

    def beat() -> None:
        while True:
            storage.record_heartbeat(trial_id)
            if stop.wait(interval):
                return

    thread = threading.Thread(target=beat, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()

