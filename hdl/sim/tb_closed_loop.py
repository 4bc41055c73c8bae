"""cocotb test: the GHDL controller drives the analytic plant, one sample per control period.

Configuration (``ARMBENCH_TB_CLOSED_LOOP``, a pickle written by :func:`write_config`): the
:class:`~armbench.hdl.golden.QuantisedDag`, the latency and the :class:`~armbench.hdl.sim.plant.PlantLoop`
arguments. Every period: the plant's samples are quantised to the input formats, driven into the entity, the
outputs read after ``valid`` are the torques applied for that period. After the run the golden model evaluates the
recorded input integers in one vectorised pass (the same as stepping it period by period, its delays starting at 0)
and every output and the ``overflow`` flag of every period are compared (bit-exact in closed loop too). The
per-joint RMS tracking error goes to ``ARMBENCH_TB_RESULT`` (JSON).
"""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import numpy as np


def write_config(path: str | Path, qdag, latency: int, loop_kwargs: dict) -> Path:
    path = Path(path)
    with path.open("wb") as fh:
        pickle.dump({"qdag": qdag, "latency": int(latency), "loop": dict(loop_kwargs)}, fh)
    return path


def golden_mismatches(qdag, rows: list[list[int]], outs: list[list[int]], flags: list[int] | None = None) -> int:
    """Periods where the outputs ``outs`` (or the ``overflow`` ``flags``, when given) differ from the golden
    model's on the input integers ``rows`` (one row per period, in time order, the delays starting from 0)."""
    if not rows:
        return 0
    names, out_names = list(qdag.dag.inputs), list(qdag.dag.outputs)
    res = qdag.evaluate_int({n: np.asarray([r[k] for r in rows]) for k, n in enumerate(names)})
    want = np.stack([np.asarray(res.values[qdag.dag.outputs[n]], dtype=object) for n in out_names], axis=1)
    bad = np.any(np.array(outs, dtype=object) != want, axis=1)
    if flags is not None:
        bad |= np.asarray(flags, dtype=bool) != res.overflow_per_sample
    return int(np.sum(bad))


try:
    import cocotb
except ImportError:  # pragma: no cover
    cocotb = None

if cocotb is not None:
    from armbench.hdl.sim.tb_vectors import reset, run_sample

    @cocotb.test()
    async def closed_loop(dut):
        """Track the reference with the HDL controller; the outputs equal the golden model's at every period."""
        from armbench.hdl.sim.plant import PlantLoop
        from armbench.hdl.sim.runner import env_path

        with env_path("ARMBENCH_TB_CLOSED_LOOP").open("rb") as fh:
            cfg = pickle.load(fh)
        qdag, latency = cfg["qdag"], cfg["latency"]
        names = list(qdag.dag.inputs)
        out_names = list(qdag.dag.outputs)
        in_ports = [getattr(dut, n) for n in names]
        out_ports = [getattr(dut, n) for n in out_names]
        loop = PlantLoop(**cfg["loop"])
        await reset(dut)
        rows, outs, flags = [], [], []
        try:
            while not loop.done:
                x = loop.observe(names)
                ints, _ = qdag.quantise_inputs(x)
                row = [int(ints[n][0]) for n in names]
                out = await run_sample(dut, in_ports, row, out_ports, latency)
                rows.append(row)
                outs.append(out)
                flags.append(int(dut.overflow.value))
                tau = {n: float(qdag.output_format(n).to_float(np.array([v]))[0])
                       for n, v in zip(out_names, out, strict=True)}
                loop.apply(tau)
        finally:
            loop.close()
        mismatches = golden_mismatches(qdag, rows, outs, flags)
        rms = loop.rms_error()
        env_path("ARMBENCH_TB_RESULT").write_text(json.dumps({
            "rms_error": rms.tolist(), "samples": len(loop.errors), "golden_mismatches": mismatches}))
        assert mismatches == 0, (f"{mismatches} control periods where the HDL outputs or overflow flag differ from "
                                 "the golden model")
