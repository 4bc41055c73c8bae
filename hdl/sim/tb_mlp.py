"""cocotb test of a generated MLP (:func:`armbench.hdl.mlp.emit_mlp_vhdl`): drive input vectors, read the outputs
and the status ports.

Run through :func:`armbench.hdl.sim.runner.run_cocotb` with ``extra_env``:

- ``ARMBENCH_MLP_VECTORS``: an ``.npz`` with ``inputs`` (N, n_obs) integers, ``latency`` (cycles), ``period_ns``,
  ``n_act``, ``early`` (N, w): per sample the offsets (1..latency cycles after its start edge, −1: none) of
  too-early starts, and ``reset_at`` (N,): per sample c > 0, a mid-run reset before it (0: none);
- ``ARMBENCH_MLP_RESULTS``: where the test writes an ``.npz`` with, per sample, ``outputs`` (N, n_act),
  ``overflow`` (N,) and ``counts`` (N, 2: ``overflow_count``, ``missed_count``), read with the outputs.

The comparison with the golden model is done by the caller on the results file (so a mismatch report can show
the vectors); this module fails when ``done`` is not low half a cycle before and high half a cycle after the
documented latency (counted from the edge that samples ``start``), when it rises at any other time, or when a
reset leaves something non-zero. Each start follows the last sample's done edge by one cycle (in the done cycle:
the closest spacing the design accepts).

- A too-early start (offset c) drives ``start`` for the edge c cycles after the sample's start edge, with every
  input bitwise inverted (held until the sample's outputs are read): the design must ignore it (its outputs stay
  the accepted sample's, ``done`` rises once) and count it in ``missed_count``. Offset ``latency`` is the edge
  where ``done`` rises, the last one that is too early.
- A mid-run reset (c before sample k) starts a sample of inverted inputs and holds ``rst`` for the one edge c
  cycles after its start edge: right after that edge the outputs, ``done`` and the status ports must be 0, and the
  interrupted sample must never raise ``done``; sample k follows ``latency + 1`` cycles later.

Four simulator wake-ups per plain vector (one of them counting done's rises), so 10,000 vectors take seconds.
"""

from __future__ import annotations

import cocotb
import numpy as np
from armbench.hdl.sim.runner import env_path
from armbench.hdl.sim.tb_vectors import STATUS_PORTS
from cocotb.clock import Clock
from cocotb.triggers import FallingEdge, RisingEdge, Timer
from cocotb.utils import get_sim_time

# order of the events of one half-cycle point: drop a too-early start, check done low, drive one, read the outputs
_OFF, _LOW, _ON, _READ = range(4)


def _bits(handle) -> int:
    """A port as an unsigned integer (a std_logic as 0 or 1)."""
    value = handle.value
    return value.to_unsigned() if hasattr(value, "to_unsigned") else int(value)


async def _record_rises(signal, times: list[float]) -> None:
    """Append the simulation time (ns) of every rising edge of ``signal`` to ``times``."""
    while True:
        await RisingEdge(signal)
        times.append(get_sim_time("ns"))


def _drive(ports, values) -> None:
    """Set each port to its integer."""
    for p, value in zip(ports, values, strict=True):
        p.value = int(value)


@cocotb.test()
async def mlp_vectors(dut):
    """Every input vector through the DUT, one after the other (start, wait for done, read act_j and the status),
    with the too-early starts and mid-run resets the vectors ask for."""
    data = np.load(env_path("ARMBENCH_MLP_VECTORS"))
    inputs = np.asarray(data["inputs"], dtype=np.int64)
    latency = int(data["latency"])
    period = float(data["period_ns"])
    n, n_obs = inputs.shape
    n_act = int(data["n_act"])
    early = [sorted(int(c) for c in row if c >= 0) for row in data["early"]] if "early" in data else [[]] * n
    reset_at = [int(c) for c in data["reset_at"]] if "reset_at" in data else [0] * n
    obs_ports = [getattr(dut, f"obs_{i}") for i in range(n_obs)]
    act_ports = [getattr(dut, f"act_{j}") for j in range(n_act)]
    Clock(dut.clk, period, unit="ns", impl="gpi").start()
    dut.start.value = 0
    dut.rst.value = 1
    _drive(obs_ports, [0] * n_obs)
    for _ in range(3):
        await RisingEdge(dut.clk)
    await FallingEdge(dut.clk)
    dut.rst.value = 0
    rises: list[float] = []
    cocotb.start_soon(_record_rises(dut.done, rises))
    outputs = np.zeros((n, n_act), dtype=np.int64)
    overflow = np.zeros(n, dtype=np.int64)
    counts = np.zeros((n, 2), dtype=np.int64)
    problems: list[tuple[int, str]] = []
    seen = 0  # done rises accounted for
    for v in range(n):  # each iteration starts half a cycle before an edge
        if reset_at[v]:
            _drive(obs_ports, [~int(x) for x in inputs[v]])
            dut.start.value = 1
            await RisingEdge(dut.clk)
            await Timer(period / 2, unit="ns")
            dut.start.value = 0
            if reset_at[v] > 1:
                await Timer((reset_at[v] - 1) * period, unit="ns")
            dut.rst.value = 1
            await Timer(period, unit="ns")  # half a cycle after the reset edge
            dut.rst.value = 0
            wrong = [f"{name}={_bits(getattr(dut, name))}" for name in
                     (*(f"act_{j}" for j in range(n_act)), "done", *STATUS_PORTS) if _bits(getattr(dut, name))]
            if wrong:
                problems.append((v, f"not at reset values right after a reset {reset_at[v]} cycles in: {wrong}"))
            await Timer((latency + 1) * period, unit="ns")  # long enough for the dropped sample to show
            if len(rises) != seen:
                problems.append((v, f"done rose for a sample interrupted by reset, at {rises[seen:]} ns"))
                seen = len(rises)
        _drive(obs_ports, inputs[v])
        dut.start.value = 1
        await RisingEdge(dut.clk)  # the edge that samples start
        t0 = get_sim_time("ns")
        events = sorted([(0.5, _OFF), (latency + 0.5, _READ)] + ([(latency - 0.5, _LOW)] if latency > 1 else [])
                        + [(c - 0.5, _ON) for c in early[v]] + [(c + 0.5, _OFF) for c in early[v]])
        at = 0.0  # cycles after the start edge
        for when, what in events:
            if when > at:
                await Timer((when - at) * period, unit="ns")
                at = when
            if what == _OFF:
                dut.start.value = 0
            elif what == _ON:
                _drive(obs_ports, [~int(x) for x in inputs[v]])
                dut.start.value = 1
            elif what == _LOW and dut.done.value != 0:
                problems.append((v, f"done is high after {latency - 1} cycles, before the documented latency "
                                    f"{latency}"))
        if dut.done.value != 1:
            problems.append((v, f"done is not high {latency} cycles after start"))
        outputs[v] = [p.value.to_signed() for p in act_ports]
        overflow[v] = _bits(dut.overflow)
        counts[v] = _bits(dut.overflow_count), _bits(dut.missed_count)
        if rises[seen:] != [t0 + latency * period]:
            problems.append((v, f"done rose at {rises[seen:]} ns, expected once at {t0 + latency * period}"))
        seen = len(rises)
        if len(problems) >= 10:
            break
    await Timer((latency + 2) * period, unit="ns")
    if len(rises) != seen:
        problems.append((n, f"done rose after the last sample, at {rises[seen:]} ns"))
    np.savez(env_path("ARMBENCH_MLP_RESULTS"), outputs=outputs, overflow=overflow, counts=counts)
    assert not problems, f"{len(problems)} problems (at most 10 shown): {problems[:10]}"
