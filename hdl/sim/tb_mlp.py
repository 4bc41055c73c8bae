"""cocotb test of a generated MLP (:func:`armbench.hdl.mlp.emit_mlp_vhdl`): drive input vectors, read the outputs.

Run through :func:`armbench.hdl.sim.runner.run_cocotb` with ``extra_env``:

- ``ARMBENCH_MLP_VECTORS``: an ``.npz`` with ``inputs`` (N, n_obs) integers, ``latency`` (cycles) and
  ``period_ns``;
- ``ARMBENCH_MLP_RESULTS``: where the test writes an ``.npz`` with ``outputs`` (N, n_act) read from the DUT.

The comparison with the golden model is done by the caller on the results file (so a mismatch report can show
the vectors); this module fails when ``done`` is not low half a cycle before and high half a cycle after the documented
latency (counted from the edge that samples ``start``). Two simulator wake-ups per vector, so 10,000 vectors
take seconds.
"""

from __future__ import annotations

import cocotb
import numpy as np
from armbench.hdl.sim.runner import env_path
from cocotb.clock import Clock
from cocotb.triggers import FallingEdge, RisingEdge, Timer


@cocotb.test()
async def mlp_vectors(dut):
    """Every input vector through the DUT, one after the other (start, wait for done, read act_j)."""
    data = np.load(env_path("ARMBENCH_MLP_VECTORS"))
    inputs = np.asarray(data["inputs"], dtype=np.int64)
    latency = int(data["latency"])
    period = float(data["period_ns"])
    n, n_obs = inputs.shape
    n_act = int(data["n_act"])
    obs_ports = [getattr(dut, f"obs_{i}") for i in range(n_obs)]
    act_ports = [getattr(dut, f"act_{j}") for j in range(n_act)]
    Clock(dut.clk, period, unit="ns", impl="gpi").start()
    dut.start.value = 0
    dut.rst.value = 1
    for p in obs_ports:
        p.value = 0
    for _ in range(3):
        await RisingEdge(dut.clk)
    await FallingEdge(dut.clk)
    dut.rst.value = 0
    outputs = np.zeros((n, n_act), dtype=np.int64)
    for v in range(n):
        for p, value in zip(obs_ports, inputs[v], strict=True):
            p.value = int(value)
        dut.start.value = 1
        await RisingEdge(dut.clk)  # the edge that samples start
        await Timer(period / 2, unit="ns")
        dut.start.value = 0
        if latency > 1:  # half a cycle before the documented edge: not done yet
            await Timer((latency - 1) * period, unit="ns")
            assert dut.done.value == 0, f"vector {v}: done is high after {latency - 1} cycles, before the " \
                                        f"documented latency {latency}"
        await Timer(period, unit="ns")  # half a cycle after it
        assert dut.done.value == 1, f"vector {v}: done is not high {latency} cycles after start"
        outputs[v] = [p.value.to_signed() for p in act_ports]
    np.savez(env_path("ARMBENCH_MLP_RESULTS"), outputs=outputs)
