"""Result files: every file written appears whole or not at all (a temporary file in the same folder, then a
rename); values made plain for JSON/YAML; JSON read back; matplotlib figures saved without a display."""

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


__all__ = ["pyplot", "read_json", "save_figure_atomically", "to_plain", "write_atomically", "write_json_atomically",
           "write_text_atomically"]
