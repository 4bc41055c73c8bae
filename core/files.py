"""Result files: every file written appears whole or not at all (a temporary file in the same folder, then a
rename); values made plain for JSON/YAML; JSON read back; matplotlib figures saved without a display; output
folders and files checked before a command starts its work (:func:`check_output_dir`, :func:`check_output_file`)."""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any


def to_plain(obj: Any) -> Any:
    """numpy scalars/arrays and tuples to plain JSON values; non-finite floats to strings."""
    import numpy as np

    if isinstance(obj, dict):
        return {str(k): to_plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_plain(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else str(f)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, Path):
        return str(obj)
    return obj


def read_json(path: str | Path) -> Any:
    """The JSON value in the file ``path`` (UTF-8)."""
    return json.loads(Path(path).read_text(encoding="utf-8"))


def write_text_atomically(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder and a rename."""
    write_atomically(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def pyplot() -> Any:
    """matplotlib's pyplot on the Agg backend (no display needed), for figures saved as files."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure_atomically(fig: Any, path: str | Path, dpi: int = 110) -> None:
    """Save a matplotlib figure as PNG to ``path`` atomically."""
    write_atomically(path, lambda tmp: fig.savefig(tmp, format="png", dpi=dpi))


def write_atomically(path: str | Path, write: Callable[[Path], None]) -> None:
    """Call ``write(tmp)`` on a temporary path in ``path``'s folder (created), then rename it to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    tmp = Path(name)
    try:
        write(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _json_default(x: Any) -> Any:
    import numpy as np

    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON-serialisable: {type(x).__name__}")


def write_json_atomically(path: str | Path, data: Any, indent: int = 1) -> Path:
    """Write ``data`` as JSON to ``path`` atomically (numpy arrays and scalars, paths allowed; NaN stays NaN);
    returns the path."""
    write_text_atomically(Path(path), json.dumps(data, indent=indent, default=_json_default))
    return Path(path)


def _usable_folder(folder: Path, option: str, given: str, expected: str = "a folder") -> None:
    """``UsageError`` unless ``folder`` is, or can be created as, a folder this process can write files into;
    creates it."""
    from armbench.core.errors import UsageError

    try:
        if folder.exists() and not folder.is_dir():
            raise UsageError(f"{option} {given}: expected {expected}, but "
                             f"{'it' if str(folder) == given else folder} is a file")
        for parent in folder.parents:  # the nearest existing ancestor must be a folder
            if parent.exists():
                if not parent.is_dir():
                    raise UsageError(f"{option} {given}: expected {expected}, but {parent} is a file")
                break
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UsageError(f"{option} {given}: cannot create the folder {folder} ({exc.strerror or exc})") from None
        try:  # the only reliable test of writability (permissions, read-only mounts, ACLs)
            fd, name = tempfile.mkstemp(dir=folder, prefix=".write-check.", suffix=".tmp")
            os.close(fd)
            os.unlink(name)
        except OSError as exc:
            raise UsageError(f"{option} {given}: the folder {folder} is not writable ({exc.strerror or exc})") \
                from None
    except ValueError as exc:  # e.g. an embedded NUL byte
        if isinstance(exc, UsageError):
            raise
        raise UsageError(f"{option} {given!r}: not a usable path ({exc})") from None


def check_output_dir(path: str | Path, option: str = "--out") -> Path:
    """The output folder ``path``, created if missing, once checked to take files: ``UsageError`` naming ``option``
    if it is empty, is a file, lies under a file, or cannot be created or written into."""
    from armbench.core.errors import UsageError

    if not str(path).strip():
        raise UsageError(f"{option}: expected a folder path, got {str(path)!r}")
    _usable_folder(Path(path), option, str(path))
    return Path(path)


def check_output_file(path: str | Path, option: str = "--out") -> Path:
    """The output file ``path`` once checked: not a folder, and its folder (created if missing) takes files;
    ``UsageError`` naming ``option`` otherwise. The file itself is not created."""
    from armbench.core.errors import UsageError

    text = str(path)
    if not text.strip():
        raise UsageError(f"{option}: expected a file path, got {text!r}")
    p = Path(path)
    try:
        is_dir = p.is_dir()
    except ValueError as exc:
        raise UsageError(f"{option} {text!r}: not a usable path ({exc})") from None
    if is_dir or text.endswith(("/", os.sep)):
        raise UsageError(f"{option} {text}: expected a file path, but it is a folder")
    _usable_folder(p.parent, option, text, "a file path in a folder")
    return p


__all__ = ["check_output_dir", "check_output_file", "pyplot", "read_json", "save_figure_atomically", "to_plain",
           "write_atomically", "write_json_atomically", "write_text_atomically"]


# -- units of files written whole, and the signals that could cut them ------------------------------------------
def file_sha256(path: str | Path) -> str:
    """The SHA-256 of the file ``path`` (hex), read in 1 MiB blocks."""
    import hashlib

    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def fsync_path(path: str | Path) -> None:
    """Flush the file or folder ``path`` to disk (a folder: the renames into it), so that a file written after it
    (a manifest) never survives a power cut that the files it lists do not; a no-op where the system refuses."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def move_aside(path: str | Path, suffix: str = ".bad") -> Path:
    """Rename ``path`` to ``<name><suffix>`` (``<name><suffix>.1``, ... if taken) in its folder and return the new
    path: a damaged result file kept for inspection, out of the way of the glob that finds the good ones."""
    path = Path(path)
    target = path.with_name(path.name + suffix)
    n = 0
    while target.exists():
        n += 1
        target = path.with_name(f"{path.name}{suffix}.{n}")
    os.replace(path, target)
    return target


def _say(text: str) -> None:
    """One line on stderr straight through the file descriptor: safe inside a signal handler (``print`` to a
    buffered stream that the interrupted code is writing to would raise a reentrant-call error)."""
    try:
        os.write(2, (text.rstrip("\n") + "\n").encode("utf-8", "replace"))
    except OSError:
        pass


class StopSignals:
    """SIGINT and SIGTERM as a request to stop at the end of a unit of work (a training step, a study cell), so
    that what is being written is never cut and what is done is kept.

    Inside ``with StopSignals("armbench train runs/x", unit="step") as stop:`` the first signal sets
    ``stop.requested`` (and ``stop.signum``) and prints one line; the work checks ``stop.requested`` between units
    (``unit`` names them in that line). A second signal raises
    ``KeyboardInterrupt`` at once, except inside ``with stop.deferred():`` (files of a unit being written), where
    signals wait for the block to end and the ``abort_after``-th one raises ``KeyboardInterrupt`` and sets
    ``stop.aborted`` (a unit whose index file is written last then stays invalid, the previous one valid). Inside
    ``with stop.immediate():`` the first signal raises at once (work that has no unit boundary to stop at).

    Handlers are installed only in the main thread (elsewhere the guard does nothing) and restored on exit; a
    request seen by a nested guard is passed on to the enclosing one.
    """

    SIGNALS = ("SIGINT", "SIGTERM")

    def __init__(self, what: str, unit: str = "unit", abort_after: int = 2):
        self.what, self.unit, self.abort_after = what, unit, int(abort_after)
        self.requested, self.aborted, self.signum, self.count = False, False, None, 0
        self._depth = self._during = self._immediate = 0
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> StopSignals:
        import signal
        import threading

        if threading.current_thread() is threading.main_thread():
            for name in self.SIGNALS:
                num = getattr(signal, name)
                self._previous[num] = signal.getsignal(num)
                signal.signal(num, self._handle)
        return self

    def install(self) -> None:
        """Install the handlers again, over those a library set since (Ray's ``init`` sets its own for SIGTERM)."""
        import signal

        for num in self._previous:
            signal.signal(num, self._handle)

    def __exit__(self, *exc: Any) -> None:
        import signal

        for num, handler in self._previous.items():
            signal.signal(num, handler if handler is not None else signal.SIG_DFL)
        outer = getattr(self._previous.get(signal.SIGINT), "__self__", None)
        self._previous = {}
        if self.requested and isinstance(outer, StopSignals) and not outer.requested:
            outer.request(self.signum)

    @property
    def signal_name(self) -> str:
        """The name of the first signal received (``""`` if none)."""
        import signal

        return signal.Signals(self.signum).name if self.signum else ""

    def request(self, signum: int | None = None) -> None:
        """Ask the work to stop (as a first signal does, without the message)."""
        self.requested = True
        self.signum = self.signum or signum

    def _handle(self, signum: int, frame: Any) -> None:
        import signal

        self.count += 1
        name = signal.Signals(signum).name
        first = not self.requested
        self.request(signum)
        if self._depth:
            self._during += 1
            if self._during >= self.abort_after:
                self.aborted = True
                _say(f"{self.what}: {name} again: aborting the files being written (the last complete ones stay)")
                raise KeyboardInterrupt
            if self._during == 1:
                _say(f"{self.what}: {name}: finishing the files being written first")
            return
        if self._immediate or not first:
            raise KeyboardInterrupt
        _say(f"{self.what}: {name}: stopping after the current {self.unit} (signal again to stop at once)")

    def deferred(self) -> Any:
        """A block during which signals wait (see the class docstring)."""
        import contextlib

        @contextlib.contextmanager
        def block() -> Any:
            if not self._depth:
                self._during = 0
            self._depth += 1
            try:
                yield self
            finally:
                self._depth -= 1

        return block()

    def immediate(self) -> Any:
        """A block during which the first signal raises ``KeyboardInterrupt`` at once."""
        import contextlib

        @contextlib.contextmanager
        def block() -> Any:
            self._immediate += 1
            try:
                if self.requested:
                    raise KeyboardInterrupt
                yield self
            finally:
                self._immediate -= 1

        return block()


class ProcessSignals(StopSignals):
    """The outermost guard of a command's process: SIGINT and SIGTERM raise ``KeyboardInterrupt`` wherever they land
    (so a command ends in its clean exit, 130, as for Ctrl-C), and a job that stopped on a signal does not die by
    the next one while it unwinds to that exit.

    A :class:`StopSignals` guard inside passes its request on when it ends; from then on (the job is stopping) one
    more signal is ignored with a line saying so, and the one after ends the process at once by the signal's
    default action. Without this, a second Ctrl-C just after a checkpoint was saved would land in the exit path and
    end the process by SIGINT with a traceback. A guard that a signal stopped leaves SIGINT and SIGTERM ignored
    when it ends: the process is on its way out, and the interpreter's own exit restores the default action of a
    signal it handled, so one landing there would end the process by SIGINT. A guard stopped by :meth:`request`
    alone (an in-process ``KeyboardInterrupt``) restores the previous handlers.
    """

    def __init__(self, what: str):
        super().__init__(what, unit="command")
        self._ignored = 0

    def __exit__(self, *exc: Any) -> None:
        import signal

        if self.signum is None or not self._previous:
            super().__exit__(*exc)
            return
        for num in self._previous:  # ignored from here on, never the previous handler in between
            signal.signal(num, signal.SIG_IGN)
        self._previous = {}

    def _handle(self, signum: int, frame: Any) -> None:
        import signal

        name = signal.Signals(signum).name
        if not self.requested:
            self.request(signum)
            raise KeyboardInterrupt(f"stopped by signal {name}")
        self._ignored += 1
        if self._ignored == 1:
            _say(f"{self.what}: {name}: already stopping (signal again to end at once)")
            return
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)


__all__ += ["ProcessSignals", "StopSignals", "file_sha256", "fsync_path", "move_aside"]
