"""cocotb test: drive a generated entity sample by sample and compare every output with the golden model.

Stimuli come from the ``.npz`` in ``ARMBENCH_TB_VECTORS`` (written by :func:`write_vectors`): input port names and
integers (T, n_in), expected output integers (T, n_out), the latency. For each sample the inputs are set, strobe
is pulsed for one cycle, the test checks that ``valid`` rises exactly ``latency`` cycles after the strobe edge,
reads the outputs and compares them bit for bit; the next strobe follows at once, ``latency + 1`` cycles after the
last (the closest spacing the generated designs allow, so their delay and P registers are checked at it). The
integers read back go to ``ARMBENCH_TB_RESULT`` (.npz).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

CLOCK_NS = 10


def write_vectors(path: str | Path, inputs: dict[str, np.ndarray], expected: dict[str, np.ndarray],
                  latency: int) -> Path:
    """Save stimuli and expected outputs (port name → (T,) ints) for :func:`bit_exact`."""
    path = Path(path)
    np.savez(path, in_names=np.array(list(inputs)), in_ints=np.stack([np.asarray(v, dtype=object).astype(str)
                                                                       for v in inputs.values()], axis=1),
             out_names=np.array(list(expected)),
             out_ints=np.stack([np.asarray(v, dtype=object).astype(str) for v in expected.values()], axis=1),
             latency=np.array(latency))
    return path


def read_result(path: str | Path) -> dict[str, np.ndarray]:
    """Output port name → (T,) Python ints read back from the simulation."""
    data = np.load(path, allow_pickle=False)
    return {str(n): np.array([int(x) for x in data["out_ints"][:, k]], dtype=object)
            for k, n in enumerate(data["out_names"])}


try:  # the module is imported by pytest too (for write_vectors); cocotb only exists inside the simulator run
    import cocotb
    from cocotb.clock import Clock
    from cocotb.triggers import ClockCycles, FallingEdge, First, ReadOnly, RisingEdge, Timer
    from cocotb.utils import get_sim_time
except ImportError:  # pragma: no cover
    cocotb = None

if cocotb is not None:

    async def reset(dut) -> None:
        """Start the clock and hold the synchronous reset for 2 cycles."""
        cocotb.start_soon(Clock(dut.clk, CLOCK_NS, unit="ns").start())
        dut.rst.value = 1
        dut.strobe.value = 0
        await ClockCycles(dut.clk, 2)
        dut.rst.value = 0
        await RisingEdge(dut.clk)

    async def run_sample(dut, in_ports, values, out_ports, latency: int) -> list[int]:
        """Apply one sample, pulse strobe, wait for valid (checking the latency) and read the outputs."""
        for port, v in zip(in_ports, values, strict=True):
            port.value = int(v)
        dut.strobe.value = 1
        await RisingEdge(dut.clk)  # the strobe edge: inputs registered
        t0 = get_sim_time("ns")
        dut.strobe.value = 0
        # wait in the simulator for valid's rising edge (no Python at every cycle: the sequential designs take
        # hundreds of cycles per sample), then check it came exactly ``latency`` clock edges after the strobe's
        edge = RisingEdge(dut.valid)
        fired = await First(edge, Timer((latency + 1) * CLOCK_NS, unit="ns"))
        cycles = (get_sim_time("ns") - t0) / CLOCK_NS
        if fired is not edge:
            raise AssertionError(f"valid did not rise within {latency} cycles")
        if cycles != latency:
            raise AssertionError(f"valid rose {cycles:g} cycles after the strobe, expected {latency}")
        await ReadOnly()
        out = [p.value.to_signed() for p in out_ports]
        # leave the read-only phase at the falling edge, so that the next strobe is registered at the next rising
        # edge: strobes latency + 1 cycles apart, the closest the generated designs allow
        await FallingEdge(dut.clk)
        return out

    @cocotb.test()
    async def bit_exact(dut):
        """Every output of every sample equals the golden model's integer."""
        from armbench.hdl.sim.runner import env_path

        data = np.load(env_path("ARMBENCH_TB_VECTORS"), allow_pickle=False)
        in_ports = [getattr(dut, str(n)) for n in data["in_names"]]
        out_names = [str(n) for n in data["out_names"]]
        out_ports = [getattr(dut, n) for n in out_names]
        latency = int(data["latency"])
        stimuli = [[int(x) for x in row] for row in data["in_ints"]]
        expected = [[int(x) for x in row] for row in data["out_ints"]]
        await reset(dut)
        got, mismatches = [], []
        for k, row in enumerate(stimuli):
            out = await run_sample(dut, in_ports, row, out_ports, latency)
            got.append(out)
            if out != expected[k] and len(mismatches) < 10:
                mismatches.append((k, [(n, o, e) for n, o, e in zip(out_names, out, expected[k], strict=True)
                                       if o != e]))
        result = env_path("ARMBENCH_TB_RESULT")
        np.savez(result, out_names=np.array(out_names), out_ints=np.array(got, dtype=object).astype(str))
        assert not mismatches, f"{len(mismatches)}+ samples differ from the golden model: {mismatches}"
