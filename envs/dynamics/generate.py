"""Regenerate the checked-in numeric dynamics code from the sympy models.

    python -m armbench.envs.dynamics.generate            # writes envs/dynamics/_generated_*.py

Each seed model module provides ``build_spec()``; its generated twin is ``_generated_<robot>.py``.
"""

from __future__ import annotations

import importlib
from pathlib import Path

from armbench.core.files import write_text_atomically
from armbench.envs.dynamics.symbolic import derive, generate_module

#: robot name -> module (inside armbench.envs.dynamics) that defines build_spec()
SPEC_MODULES = {"puma560": "puma560_seed", "prob": "prob_seed"}


def generated_path(robot: str) -> Path:
    return Path(__file__).with_name(f"_generated_{robot}.py")


def source_for(robot: str) -> str:
    mod = importlib.import_module(f"armbench.envs.dynamics.{SPEC_MODULES[robot]}")
    return generate_module(derive(mod.build_spec()), generator=f"armbench.envs.dynamics.generate ({robot})")


def main(robots: list[str] | None = None) -> None:
    for robot in robots or list(SPEC_MODULES):
        path = generated_path(robot)
        write_text_atomically(path, source_for(robot))
        print(f"wrote {path}")


if __name__ == "__main__":
    import sys

    main(sys.argv[1:] or None)
