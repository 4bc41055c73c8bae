"""``armbench reproduce fpga-smc|ctc-matlab|prob-dob-ismc|fuzzy-gdo|all``: the papers' experiments re-run, "paper vs
ours".

Each reproduction (one module per paper; the papers are listed in docs/references.md) writes into its run folder
(default ``runs/reproduce/<name>/``): ``report.md`` (the markdown tables "paper vs ours", the set-up and every
choice the paper leaves open, where ours differ and why, what was not run), ``results.json`` (every comparison as
plain data) and its plots (PNG), each file written atomically. It runs on the analytic backend with the seed model
(the papers' set-up: plant = controller model) and on PyBullet (the URDF plant, same controller).

| name | paper | what is re-run | module |
|---|---|---|---|
| fpga-smc | the FPGA SMC paper | chattering-free SMC vs SMC, PUMA 560 | :mod:`.fpga_smc` |
| ctc-matlab | the CTC paper | PD / PID computed torque, PUMA 560, Tables 3–6 | :mod:`.ctc_matlab` |
| prob-dob-ismc | the P-Rob paper | DOB + integral SMC, P-Rob, Table 1 | :mod:`.prob_dob_ismc` |
| fuzzy-gdo | the fuzzy-hybrid paper | GDO-tuned fuzzy hybrid controller, PUMA 560 | :mod:`.fuzzy_gdo` |

The papers' numbers are transcribed in each module (``TABLES``, ``QUOTES``, ``TABLE1``, ``CLAIMS``) with the
table or section they come from. Nothing is tuned toward a printed number. Every random draw comes from the
env's seeded generator (``reset(seed=s)``), so the same budget gives the same tables.

The "40% noise" of the CTC and fuzzy-hybrid papers ("band limited white noise with a predefined 40% of relative to
the input signal amplitude"): the reproductions read the input signal as the plant's input, the control torque,
and set the noise's σ on each joint to 0.4 × the RMS of that joint's torque in the same controller's noise-free
run on the same plant (:func:`~armbench.experiments.reproduce.common.input_rms`).

    from armbench.experiments.reproduce import run_reproductions
    run_reproductions(["ctc-matlab"], out_root="runs/reproduce")
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

from armbench.experiments.reproduce.common import FULL, TINY, Budget, Options

#: the reproductions by name (each is the module ``name.replace("-", "_")`` of this package)
NAMES = ("fpga-smc", "ctc-matlab", "prob-dob-ismc", "fuzzy-gdo")
#: default root of the run folders
DEFAULT_OUT = "runs/reproduce"


def module(name: str) -> ModuleType:
    """The module of reproduction ``name``."""
    import importlib

    if name not in NAMES:
        raise ValueError(f"unknown reproduction {name!r}; accepted: {list(NAMES)} or 'all'")
    return importlib.import_module(f"armbench.experiments.reproduce.{name.replace('-', '_')}")


def expand(names: Sequence[str] | str) -> list[str]:
    """``"all"`` (or a list containing it) → every name; otherwise the names, checked, in the order given."""
    names = [names] if isinstance(names, str) else list(names)
    if "all" in names:
        return list(NAMES)
    for n in names:
        module(n)
    return list(dict.fromkeys(names))


def run_reproductions(
    names: Sequence[str] | str,
    out_root: str | Path = DEFAULT_OUT,
    budget: Budget = FULL,
    options: Options | None = None,
    progress: bool = True,
    echo: Callable[[str], Any] | None = print,
    command: str | None = None,
) -> dict[str, dict[str, Path]]:
    """Run the named reproductions and write each into ``out_root/<name>/``; returns the written paths by name.

    One tqdm bar counts every episode (and tuning run) of every selected reproduction. ``echo`` receives each
    report's markdown (``None``: silent). ``command`` is the command line shown at the top of each report
    (``{name}`` is replaced by the reproduction's name; default ``armbench reproduce {name}``).
    """
    from tqdm.auto import tqdm

    options = options or Options(progress=progress)
    selected = expand(names)
    plans = {n: module(n).plan(budget, options) for n in selected}
    total = sum(len(p) for p in plans.values())
    written: dict[str, dict[str, Path]] = {}
    from armbench.experiments.reproduce.report import write_report

    with tqdm(total=total, desc="reproduce", unit="run", disable=not progress) as bar:
        for name in selected:
            t0 = time.perf_counter()
            results: dict[str, Any] = {}
            for job in plans[name]:
                bar.set_postfix_str(job.key[-60:])
                results[job.key] = job.run(results)
                bar.update(1)
            report = module(name).build_report(results, budget, options)
            cmd = (command or "armbench reproduce {name}").replace("{name}", name)
            written[name] = write_report(report, Path(out_root) / name, cmd)
            if echo is not None:
                bar.clear()
                echo(report.to_markdown(cmd))
                echo(f"[{name}: {len(plans[name])} runs in {time.perf_counter() - t0:.1f} s; wrote "
                     f"{Path(out_root) / name}]\n")
    return written


__all__ = ["DEFAULT_OUT", "FULL", "NAMES", "TINY", "Budget", "Options", "expand", "module", "run_reproductions"]
