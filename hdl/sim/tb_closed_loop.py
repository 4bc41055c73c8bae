"""cocotb test: the GHDL controller drives the analytic plant, one sample per control period.

Configuration (``ARMBENCH_TB_CLOSED_LOOP``, a pickle written by :func:`write_config`): the
:class:`~armbench.hdl.golden.QuantisedDag`, the latency and the :class:`~armbench.hdl.sim.plant.PlantLoop`
arguments. Every period: the plant's samples are quantised to the input formats, driven into the entity, the
outputs read after ``valid`` are the torques applied for that period. The golden model runs beside it on the same
integers and every output is compared (bit-exact in closed loop too). The per-joint RMS tracking error goes to
``ARMBENCH_TB_RESULT`` (JSON).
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
        golden = qdag.stepper()
        loop = PlantLoop(**cfg["loop"])
        await reset(dut)
        mismatches = 0
        try:
            while not loop.done:
                x = loop.observe(names)
                ints, _ = qdag.quantise_inputs(x)
                row = [int(ints[n][0]) for n in names]
                out = await run_sample(dut, in_ports, row, out_ports, latency)
                ref = golden.step_int(dict(zip(names, row, strict=True)))
                mismatches += int(out != [ref[n] for n in out_names])
                tau = {n: float(qdag.output_format(n).to_float(np.array([v]))[0])
                       for n, v in zip(out_names, out, strict=True)}
                loop.apply(tau)
        finally:
            loop.close()
        rms = loop.rms_error()
        env_path("ARMBENCH_TB_RESULT").write_text(json.dumps({
            "rms_error": rms.tolist(), "samples": len(loop.errors), "golden_mismatches": mismatches}))
        assert mismatches == 0, f"{mismatches} control periods where the HDL outputs differ from the golden model"
