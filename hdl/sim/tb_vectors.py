"""cocotb test: drive a generated entity sample by sample and compare every output with the golden model.

Stimuli come from the ``.npz`` in ``ARMBENCH_TB_VECTORS`` (written by :func:`write_vectors`): input port names and
integers (T, n_in), expected output integers (T, n_out) and ``overflow`` flags (T,), the latency, and optionally,
per sample, the too-early strobes and the mid-run reset to drive before it. For each sample the inputs are set,
strobe is pulsed for one cycle, the test checks that ``valid`` rises exactly ``latency`` cycles after the strobe edge
and at no other time, reads the outputs and the status ports and compares them bit for bit (``overflow``, and
``overflow_count`` and ``missed_count`` against their counts since the last reset); the next strobe follows at once,
``latency + 1`` cycles after the last (the closest spacing the generated designs accept, so their delay and P
registers are checked at it).

- A too-early strobe (``early``: offsets 1..latency after a sample's strobe edge) carries other inputs (each
  integer bitwise inverted, held from then on until the sample's outputs): the design must ignore it, so the outputs
  stay the golden model's for the accepted samples only and ``missed_count`` counts it. Offset ``latency`` is the
  edge where ``valid`` rises, the last one that is too early; the next sample's strobe, one cycle later, is accepted.
- A mid-run reset (``reset_at`` = c ≥ 1 before sample k) strobes a sample of inverted inputs and holds ``rst`` for
  the one edge c cycles after it: right after that edge the outputs, ``valid``, ``overflow`` and the counters must
  be 0, the interrupted sample must never raise ``valid``, and sample k onwards must equal the golden model run
  from a fresh state (the caller's expected values, :func:`golden_expected`).

The integers and flags read back go to ``ARMBENCH_TB_RESULT`` (.npz).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

CLOCK_NS = 10
STATUS_PORTS = ("overflow", "overflow_count", "missed_count")  # see armbench.hdl.vhdl.entity_declaration


def golden_expected(qdag, vectors: Mapping[str, np.ndarray], resets: Sequence[int] = ()
                    ) -> tuple[dict[str, np.ndarray], np.ndarray, int]:
    """The golden model's answer to ``vectors`` (input name → (T,) ints) with every register back to its reset
    value (0, a state's init) at each sample index in ``resets``: (output name → (T,) ints, ``overflow`` per
    sample (T,) bool, saturations counted per node, summed)."""
    n = len(next(iter(vectors.values())))
    cuts = sorted({0, n, *(t for t in resets if 0 < t < n)})
    outs: dict[str, list[np.ndarray]] = {name: [] for name in qdag.dag.outputs}
    flags, saturations = [], 0
    for lo, hi in zip(cuts, cuts[1:], strict=False):
        res = qdag.evaluate_int({k: np.asarray(v)[lo:hi] for k, v in vectors.items()})
        for name, i in qdag.dag.outputs.items():
            outs[name].append(np.asarray(res.values[i], dtype=object))
        flags.append(res.overflow_per_sample)
        saturations += int(sum(res.overflows.values()))
    return ({name: np.concatenate(parts) for name, parts in outs.items()}, np.concatenate(flags).astype(bool),
            saturations)


def write_vectors(path: str | Path, inputs: dict[str, np.ndarray], expected: dict[str, np.ndarray],
                  latency: int, overflow: np.ndarray | None = None, early: Mapping[int, Sequence[int]] | None = None,
                  reset_at: Mapping[int, int] | None = None) -> Path:
    """Save stimuli and expected outputs (port name → (T,) ints) for :func:`bit_exact`.

    :param overflow: the expected ``overflow`` per sample (T,) bool (default: all False).
    :param early: sample index → offsets (cycles, 1..latency) after its strobe edge of too-early strobes.
    :param reset_at: sample index k → c: before sample k, a sample interrupted by ``rst`` c cycles (1..latency)
        after its strobe edge.
    :raises ValueError: an offset outside 1..latency, or twice for one sample.
    """
    path = Path(path)
    n = len(next(iter(inputs.values())))
    early, reset_at = dict(early or {}), dict(reset_at or {})
    width = max((len(v) for v in early.values()), default=0) or 1
    early_arr = np.full((n, width), -1, dtype=np.int64)
    for k, offsets in early.items():
        early_arr[k, :len(offsets)] = sorted(offsets)
    reset_arr = np.zeros(n, dtype=np.int64)
    for k, c in reset_at.items():
        reset_arr[k] = c
    bad = [int(c) for c in (*early_arr[early_arr >= 0], *reset_arr[reset_arr != 0]) if not 1 <= c <= latency]
    if bad or any(len(set(v)) != len(v) for v in early.values()):
        raise ValueError(f"strobe and reset offsets must be distinct and in 1..{latency} (the latency), got "
                         f"{bad or early}")
    np.savez(path, in_names=np.array(list(inputs)), in_ints=np.stack([np.asarray(v, dtype=object).astype(str)
                                                                       for v in inputs.values()], axis=1),
             out_names=np.array(list(expected)),
             out_ints=np.stack([np.asarray(v, dtype=object).astype(str) for v in expected.values()], axis=1),
             overflow=np.zeros(n, dtype=bool) if overflow is None else np.asarray(overflow, dtype=bool),
             early=early_arr, reset_at=reset_arr, latency=np.array(latency))
    return path


def read_result(path: str | Path) -> dict[str, np.ndarray]:
    """Output port name → (T,) Python ints read back from the simulation."""
    data = np.load(path, allow_pickle=False)
    return {str(n): np.array([int(x) for x in data["out_ints"][:, k]], dtype=object)
            for k, n in enumerate(data["out_names"])}


def read_overflow(path: str | Path) -> np.ndarray:
    """The ``overflow`` flag read back with every sample's outputs, (T,) bool."""
    return np.asarray(np.load(path, allow_pickle=False)["overflow"], dtype=bool)


@dataclasses.dataclass
class VectorRun:
    """A :func:`simulate_vectors` run: the simulation, the expected and the read-back outputs and flags."""

    sim: object  # armbench.hdl.sim.runner.SimResult
    expected: dict[str, np.ndarray]  # output port → (T,) ints
    expected_overflow: np.ndarray  # (T,) bool
    saturations: int  # the golden model's saturations, per node, summed
    got: dict[str, np.ndarray] | None  # None when the simulation wrote no result
    got_overflow: np.ndarray | None

    @property
    def outputs_differing(self) -> int | None:
        if self.got is None:
            return None
        return int(sum(int(np.sum(self.got[p] != np.asarray(v, dtype=object))) for p, v in self.expected.items()))

    @property
    def overflow_differing(self) -> int | None:
        if self.got_overflow is None:
            return None
        return int(np.sum(self.got_overflow != self.expected_overflow))


def simulate_vectors(qdag, design, vhdl_path: str | Path, build_dir: str | Path, vectors: Mapping[str, np.ndarray],
                     *, early: Mapping[int, Sequence[int]] | None = None, reset_at: Mapping[int, int] | None = None
                     ) -> VectorRun:
    """GHDL + cocotb (:func:`bit_exact`): ``design`` (a :class:`~armbench.hdl.vhdl.VhdlDesign` in ``vhdl_path``) on
    ``vectors`` (graph input name → (T,) ints), with too-early strobes and mid-run resets as in
    :func:`write_vectors`; the expected values are the golden model's, fresh after each reset."""
    from .runner import run_cocotb

    build_dir = Path(build_dir).resolve()  # the simulator runs in its own directory
    build_dir.mkdir(parents=True, exist_ok=True)
    expected_by_name, overflow, saturations = golden_expected(qdag, vectors, sorted(dict(reset_at or {})))
    expected = {design.ports_out[name]: v for name, v in expected_by_name.items()}
    inputs = {design.ports_in[name]: np.asarray(vectors[name]) for name in qdag.dag.inputs}
    vec = write_vectors(build_dir / "vectors.npz", inputs, expected, design.latency, overflow, early, reset_at)
    result = build_dir / "result.npz"
    result.unlink(missing_ok=True)
    sim = run_cocotb([vhdl_path], design.entity, "armbench.hdl.sim.tb_vectors", build_dir / "ghdl",
                     extra_env={"ARMBENCH_TB_VECTORS": str(vec), "ARMBENCH_TB_RESULT": str(result)},
                     testcase="bit_exact", build_root=build_dir / "ghdl-build")
    got = read_result(result) if result.exists() else None
    got_overflow = read_overflow(result) if result.exists() else None
    return VectorRun(sim, expected, overflow, saturations, got, got_overflow)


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

    def _inverted(values) -> list[int]:
        """Other inputs in the same formats: every integer bitwise inverted (−v − 1)."""
        return [~int(v) for v in values]

    def _uint(handle) -> int:
        """A port's value as an unsigned integer (a std_logic as 0 or 1)."""
        value = handle.value
        return value.to_unsigned() if hasattr(value, "to_unsigned") else int(value)

    async def run_sample(dut, in_ports, values, out_ports, latency: int, early: Sequence[int] = (),
                         strobe_times: list[float] | None = None) -> list[int]:
        """Apply one sample, pulse strobe, wait for valid (checking the latency) and read the outputs; with
        ``early``, too-early strobes (inverted inputs) at those offsets (1..latency cycles) after the strobe edge.
        The time (ns) of the strobe edge is appended to ``strobe_times``."""
        for port, v in zip(in_ports, values, strict=True):
            port.value = int(v)
        dut.strobe.value = 1
        await RisingEdge(dut.clk)  # the strobe edge: inputs registered
        t0 = get_sim_time("ns")
        if strobe_times is not None:
            strobe_times.append(t0)
        dut.strobe.value = 0
        if early:
            at = 0  # the edge we are at, counted from the strobe edge
            for c in sorted(early):
                if c - 1 > at:
                    await ClockCycles(dut.clk, c - 1 - at)
                await FallingEdge(dut.clk)
                for port, v in zip(in_ports, _inverted(values), strict=True):
                    port.value = v
                dut.strobe.value = 1
                await RisingEdge(dut.clk)  # edge c: this strobe must be ignored
                dut.strobe.value = 0
                at = c
            if latency > at:
                await ClockCycles(dut.clk, latency - at)
            cycles = (get_sim_time("ns") - t0) / CLOCK_NS
        else:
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
        if dut.valid.value != 1:
            raise AssertionError(f"valid is not high {cycles:g} cycles after the strobe")
        out = [p.value.to_signed() for p in out_ports]
        # leave the read-only phase at the falling edge, so that the next strobe is registered at the next rising
        # edge: strobes latency + 1 cycles apart, the closest the generated designs accept
        await FallingEdge(dut.clk)
        return out

    async def interrupted_sample(dut, in_ports, values, out_names, latency: int, at: int) -> list[str]:
        """Strobe a sample (inverted ``values``) and reset the design ``at`` cycles after its strobe edge, for one
        edge; what is not at its reset value right after that edge (outputs, valid, the status ports)."""
        for port, v in zip(in_ports, _inverted(values), strict=True):
            port.value = v
        dut.strobe.value = 1
        await RisingEdge(dut.clk)
        dut.strobe.value = 0
        if at > 1:
            await ClockCycles(dut.clk, at - 1)
        await FallingEdge(dut.clk)
        dut.rst.value = 1
        await RisingEdge(dut.clk)  # the reset edge
        dut.rst.value = 0
        await ReadOnly()
        wrong = [f"{name}={_uint(getattr(dut, name))}" for name in (*out_names, "valid", *STATUS_PORTS)
                 if _uint(getattr(dut, name)) != 0]
        await FallingEdge(dut.clk)
        await ClockCycles(dut.clk, latency + 1)  # long enough for the interrupted sample to show, were it not gone
        await FallingEdge(dut.clk)
        return wrong

    async def _record_rises(signal, times: list[float]) -> None:
        """Append the simulation time (ns) of every rising edge of ``signal`` to ``times``."""
        while True:
            await RisingEdge(signal)
            times.append(get_sim_time("ns"))

    @cocotb.test()
    async def bit_exact(dut):
        """Every output and ``overflow`` flag of every sample equals the golden model's, the counters count, and
        too-early strobes and mid-run resets (when the vectors have them) behave as documented."""
        from armbench.hdl.sim.runner import env_path

        data = np.load(env_path("ARMBENCH_TB_VECTORS"), allow_pickle=False)
        in_ports = [getattr(dut, str(n)) for n in data["in_names"]]
        out_names = [str(n) for n in data["out_names"]]
        out_ports = [getattr(dut, n) for n in out_names]
        latency = int(data["latency"])
        stimuli = [[int(x) for x in row] for row in data["in_ints"]]
        expected = [[int(x) for x in row] for row in data["out_ints"]]
        want_overflow = [bool(x) for x in data["overflow"]]
        early = [[int(c) for c in row if c >= 0] for row in data["early"]]
        reset_at = [int(c) for c in data["reset_at"]]
        full = (1 << len(dut.overflow_count.value)) - 1  # the counters saturate there
        await reset(dut)
        rises: list[float] = []
        cocotb.start_soon(_record_rises(dut.valid, rises))
        got, got_overflow, mismatches = [], [], []
        overflows = missed = seen = 0  # the counters expected since the last reset; valid rises checked so far
        for k, row in enumerate(stimuli):
            if reset_at[k]:
                wrong = await interrupted_sample(dut, in_ports, row, out_names, latency, reset_at[k])
                if wrong:
                    mismatches.append((k, f"not at reset values right after a reset: {wrong}"))
                if len(rises) != seen:
                    mismatches.append((k, f"valid rose for a sample interrupted by reset, at {rises[seen:]} ns"))
                seen, overflows, missed = len(rises), 0, 0
            edges: list[float] = []
            out = await run_sample(dut, in_ports, row, out_ports, latency, early[k], edges)
            t0 = edges[0]
            flag = _uint(dut.overflow)  # read with the outputs (run_sample returns at the next falling edge)
            overflows = min(overflows + int(want_overflow[k]), full)
            missed = min(missed + len(early[k]), full)
            counts = (_uint(dut.overflow_count), _uint(dut.missed_count))
            got.append(out)
            got_overflow.append(flag)
            problems = [(n, o, e) for n, o, e in zip(out_names, out, expected[k], strict=True) if o != e]
            if flag != want_overflow[k]:
                problems.append(("overflow", flag, int(want_overflow[k])))
            if counts != (overflows, missed):
                problems.append(("overflow_count, missed_count", counts, (overflows, missed)))
            if rises[seen:] != [t0 + latency * CLOCK_NS]:
                problems.append(("valid rises (ns)", rises[seen:], [t0 + latency * CLOCK_NS]))
            seen = len(rises)
            if problems and len(mismatches) < 10:
                mismatches.append((k, problems))
        await ClockCycles(dut.clk, latency + 2)
        if len(rises) != seen:
            mismatches.append(("end", f"valid rose after the last sample, at {rises[seen:]} ns"))
        result = env_path("ARMBENCH_TB_RESULT")
        np.savez(result, out_names=np.array(out_names), out_ints=np.array(got, dtype=object).astype(str),
                 overflow=np.array(got_overflow, dtype=bool))
        assert not mismatches, f"{len(mismatches)}+ samples differ from the golden model: {mismatches}"
