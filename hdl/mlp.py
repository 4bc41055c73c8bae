"""The layer-structured fixed-point MLP: quantisation, bit-exact integer golden model, VHDL-2008 with a reuse factor.

Entry points (for ``armbench export-hdl --controller policy:PATH``)::

    qmlp = armbench.hdl.mlp.quantise_mlp(spec, observations, ...)     # per-layer formats from range analysis
    ints, _ = qmlp.quantise_obs(obs)                                    # raw observations → input integers
    out  = armbench.hdl.mlp.golden_mlp(qmlp, ints)                      # integers of the actions (bit-exact)
    acts = qmlp.actions(out)                                            # → float actions
    emitted = armbench.hdl.mlp.emit_mlp_vhdl(qmlp, reuse=R, out_dir=...)  # writes policy_mlp.vhd → EmittedMlp
    qmlp.report(observations)                                           # bits per signal, SQNR, overflow counts
    run = armbench.hdl.mlp.simulate_mlp_handshake(qmlp, emitted, ints, build_dir)  # GHDL: outputs and status

Arithmetic (the same in :func:`golden_mlp` and the VHDL). Stage 0 normalises the raw observation as VecNormalize
does (a diagonal layer: weight 1/σ, bias −μ/σ, saturated at ±clip_obs); then each dense layer computes, for every
output j, the exact integer sum ``acc_j = b_j + Σ_k W_jk·x_k`` (fraction bits f_x + f_w, accumulator wide enough
for any input: no overflow inside a layer), re-aligns it to the layer's output format with the rounding mode
(``"nearest"``: round half up; ``"truncate"``: floor) and saturates it to ``[lo, hi]``. ReLU is exact and fused
into the saturation (``lo = 0``); tanh (hidden layers) and the output squash ``low + (tanh(a) + 1)(high − low)/2``
are ROMs addressed by the saturated pre-activation (``table_bits`` wide, range ±``table_range``), whose entries
are f(address value) rounded to nearest; the output clip of PPO is the saturation bounds.

Hardware (:func:`emit_mlp_vhdl`): layers run one after the other; a layer with P weight products and reuse factor
R has ``m = ceil(P/R)`` multipliers, rounded up to a divisor or a multiple of its n_out (products in input-major
order: multiplier i then only ever feeds the accumulators j ≡ i mod m, one adder per accumulator and no product
multiplexer), each doing one product per clock for ``C = ceil(P/m)`` ≤ R cycles. A layer's weights are one ROM
(word t: the m weights of cycle t) read synchronously, which Yosys maps to block RAM. Each product passes
:data:`MAC_PIPELINE` = 5 registers before it is accumulated (no path is longer than one carry chain or one
multiplier), then re-align, saturation compare and saturation select take one cycle each; a table adds one ROM
read per output (the ROM exists once) and 2 cycles. Latency of a layer (:func:`layer_latency`): ``C + 8`` cycles,
``C + 10 + n_out`` with a table; the whole net: their sum, from the clock edge that samples ``start = '1'`` to the
one after which ``done = '1'`` (one cycle) and the outputs hold the result.

Handshake and status, as in every generated controller (:func:`~armbench.hdl.vhdl.entity_declaration`), with
start/done for strobe/valid: one sample in flight; a start before the done cycle (fewer than latency + 1 cycles
after the last accepted one) is ignored (inputs not sampled, the sample in flight undisturbed) and counted in
``missed_count``; ``overflow`` (with ``done``) is :func:`golden_mlp`'s ``overflow_per_sample``: some stage saturated
an output at a bound that is not the law's own (:attr:`QLayer.law_bounds`). The law's bounds: a ReLU's zero, the
VecNormalize clip at ±clip_obs, the PPO action clip, and a tanh or squash table's address range ±table_range (the
activation as built is f(clip(a, ±table_range)); at the default 4, tanh is within 6.7e-4 of ±1 there); the
others (a ReLU's upper bound, both bounds of an identity hidden layer, a clip bound that does not fit its format
and so is the format's limit) are overflows. ``overflow_count`` counts samples with ``overflow`` since reset; a
synchronous ``rst`` at any time drops the sample in flight and clears the outputs and the status.

What is shared with the graph path (:mod:`.fixed`, :mod:`.golden`, :mod:`.vhdl`, :mod:`.sim`) and what is not:
formats, rounding and saturation of values are :class:`~armbench.hdl.fixed.FixedFormat`'s and
:func:`~armbench.hdl.fixed.shift_right`/:func:`~armbench.hdl.fixed.clip_ints`; formats from ranges are
:func:`~armbench.hdl.ranges.width_format`; GHDL runs through :func:`~armbench.hdl.sim.runner.run_cocotb`. The
golden model, the VHDL template and the testbench are this module's own: the graph path evaluates and emits one
scalar node at a time (a 64 × 64 layer would be 4096 product nodes, each with its own multiplier or a slot of a
shared one), where a layer here is a matrix product in the golden model and, in hardware, multipliers reading
their weights from a block-RAM ROM with a start/done handshake instead of strobe/valid.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from armbench.core.files import write_text_atomically

from .fixed import INT64_SAFE_BITS, FixedFormat, Rounding, as_ints, check_rounding, clip_ints, shift_right
from .frontends.policy import ACTIVATIONS, MlpSpec
from .golden import sqnr_db
from .ranges import width_format
from .synth import ECP5_45F_MULT18
from .vhdl import COUNTER_BITS, bit_string, dsp_blocks, status_reset_lines, status_signal_lines, status_update_lines

#: MULT18X18D blocks of the ECP5 LFE5U-45F (the synthesis target)
ECP5_45F_MULTIPLIERS = ECP5_45F_MULT18
MLP_ENTITY = "policy_mlp"  # the generated entity, in <out_dir>/policy_mlp.vhd
MAX_CONST_BITS = 31  # weights and table entries are VHDL integers
#: registers a product passes before it is accumulated: ROM word, operands, operands again, product, product again
MAC_PIPELINE = 5


@dataclasses.dataclass
class QLayer:
    """One quantised stage: ``acc = b + W x`` (or ``b + w ⊙ x`` when ``diagonal``), re-aligned to ``out_fmt``,
    saturated to ``[lo, hi]``, then looked up in ``table`` (ints of ``table_fmt``) when it has one.

    ``law_bounds`` (at lo, at hi): saturating at that bound is the policy's own limit (a ReLU's zero, the
    VecNormalize or PPO clip, a table's address range), not an overflow; every other saturation is one."""

    name: str
    weight: np.ndarray  # int64 (n_out, n_in); for a diagonal stage (n,) on the diagonal
    bias: np.ndarray  # int64 (n_out,), fraction bits in_fmt.frac + w_fmt.frac
    in_fmt: FixedFormat
    w_fmt: FixedFormat
    out_fmt: FixedFormat
    lo: int
    hi: int
    activation: str  # "relu" | "identity" | "tanh" | "squash" | "clip"
    table: np.ndarray | None = None
    table_fmt: FixedFormat | None = None
    diagonal: bool = False
    law_bounds: tuple[bool, bool] = (False, False)

    @property
    def n_out(self) -> int:
        return int(self.bias.shape[0])

    @property
    def n_in(self) -> int:
        return self.n_out if self.diagonal else int(self.weight.shape[1])

    @property
    def acc_frac(self) -> int:
        return self.in_fmt.frac + self.w_fmt.frac

    @property
    def result_fmt(self) -> FixedFormat:
        """Format of what the stage hands on (the table's when it has one)."""
        return self.table_fmt if self.table is not None else self.out_fmt

    def dense_weight(self) -> np.ndarray:
        return np.diag(self.weight) if self.diagonal else self.weight

    @property
    def acc_width(self) -> int:
        """Bits (signed) that hold ``acc`` for any input of ``in_fmt``: no overflow inside a stage."""
        peak_x = max(abs(self.in_fmt.min_int), abs(self.in_fmt.max_int))
        w = np.abs(self.dense_weight()).astype(object)
        bound = max(int(abs(int(b))) + int(sum(w[j])) * peak_x for j, b in enumerate(self.bias))
        return bound.bit_length() + 1

    def products(self) -> list[tuple[int, int, int]]:
        """Weight products ``(j, k, w)`` in input-major order (k outer, j inner): all of a dense stage (zeros
        included, so product p feeds output p mod n_out), the diagonal of a diagonal one (product p feeds p)."""
        if self.diagonal:
            return [(j, j, int(self.weight[j])) for j in range(self.n_out)]
        W = self.weight
        return [(j, k, int(W[j, k])) for k in range(self.n_in) for j in range(self.n_out)]


@dataclasses.dataclass
class QuantisedMlp:
    """A quantised :class:`MlpSpec`: input format of the raw observation, stages, rounding."""

    spec: MlpSpec
    in_fmt: FixedFormat
    layers: list[QLayer]
    rounding: Rounding
    params: dict

    @property
    def out_fmt(self) -> FixedFormat:
        return self.layers[-1].result_fmt

    def quantise_obs(self, obs: np.ndarray) -> tuple[np.ndarray, int]:
        """Raw observations (..., n_obs) → input integers (saturating); (ints, number saturated)."""
        return self.in_fmt.quantise(np.asarray(obs, dtype=np.float64), self.rounding)

    def actions(self, out_ints: np.ndarray) -> np.ndarray:
        """Output integers → actions (float)."""
        return self.out_fmt.to_float(out_ints)

    def report(self, observations: np.ndarray) -> dict:
        """Quantisation report on ``observations`` (N, n_obs): bits per signal, overflow counts (a stage's outputs
        saturated at a bound that is not the law's, :attr:`QLayer.law_bounds`; samples with an overflow), SQNR (dB)
        and max |error| of the actions against the float policy."""
        obs = np.asarray(observations, dtype=np.float64)
        ints, n_in_over = self.quantise_obs(obs)
        out, trace = golden_mlp(self, ints, trace=True)
        ref = self.spec.forward(obs)
        got = self.actions(out)
        signals = [dict(signal="input", format=str(self.in_fmt), overflows=n_in_over)]
        for layer, over in zip(self.layers, trace["overflows"], strict=True):
            signals.append(dict(signal=f"{layer.name}.weight", format=str(layer.w_fmt), overflows=0))
            signals.append(dict(signal=f"{layer.name}.acc", format=f"s{layer.acc_width}.{layer.acc_frac}",
                                overflows=0))
            signals.append(dict(signal=f"{layer.name}.out", format=str(layer.out_fmt), overflows=over,
                                saturation=[layer.lo, layer.hi], law_bounds=list(layer.law_bounds)))
            if layer.table is not None:
                signals.append(dict(signal=f"{layer.name}.table", format=str(layer.table_fmt), overflows=0,
                                    entries=len(layer.table)))
        return dict(samples=int(obs.shape[0]), overflow_samples=int(np.count_nonzero(trace["overflow_per_sample"])),
                    sqnr_db=sqnr_db(ref, got),
                    max_abs_error=float(np.max(np.abs(got - ref))), signals=signals)


# -- quantisation ----------------------------------------------------------------------------------------------
def _weight_format(values: np.ndarray, width: int, name: str, overrides: Mapping[str, FixedFormat]) -> FixedFormat:
    """``width`` bits with the most fraction bits that hold every weight (or the override ``<name>.weight``)."""
    if f"{name}.weight" in overrides:
        return overrides[f"{name}.weight"]
    return width_format(float(np.min(values)), float(np.max(values)), width, 0)


def _act_format(lo: float, hi: float, width: int, margin_bits: int, name: str,
                overrides: Mapping[str, FixedFormat]) -> FixedFormat:
    """``width`` bits holding [lo, hi] with ``margin_bits`` headroom (or the override ``<name>.out``).

    :raises ValueError: when that leaves no fraction bit."""
    if f"{name}.out" in overrides:
        return overrides[f"{name}.out"]
    fmt = width_format(lo, hi, width, margin_bits)
    if fmt.frac < 0:
        raise ValueError(f"{name}: its values reach {max(abs(lo), abs(hi)):.3g}, which needs more than the "
                         f"{width} bits allowed even without fraction bits; raise act_width or override "
                         f"'{name}.out'")
    return fmt


def _quantise_weights(w: np.ndarray, fmt: FixedFormat, name: str) -> np.ndarray:
    """Weights as integers of ``fmt`` (nearest); an error if any does not fit."""
    ints, over = fmt.quantise(w, "nearest")
    if over:
        raise ValueError(f"{name}: {over} weights do not fit {fmt} (max |w| = {np.max(np.abs(w)):.4g})")
    return np.asarray(ints, dtype=np.int64)


def _bias_ints(b: np.ndarray, frac: int, name: str) -> np.ndarray:
    """Biases as int64 integers at ``frac`` fraction bits (nearest); an error beyond 62 bits and sign."""
    ints, over = FixedFormat(INT64_SAFE_BITS + 1, frac).quantise(b, "nearest")
    if over:
        raise ValueError(f"{name}: biases need more than {INT64_SAFE_BITS} bits at {frac} fraction bits")
    return as_ints(ints)


def _table(fn, addr: FixedFormat, fmt: FixedFormat, name: str) -> np.ndarray:
    """The ROM of ``fn`` over every value of ``addr`` (in address order), as integers of ``fmt``."""
    x = addr.to_float(np.arange(addr.min_int, addr.max_int + 1, dtype=np.int64))
    ints, over = fmt.quantise(fn(x), "nearest")
    if over:
        raise ValueError(f"{name}: table values do not fit {fmt}")
    return np.asarray(ints, dtype=np.int64)


def _clip_bounds(fmt: FixedFormat, lo: float, hi: float) -> tuple[int, int, tuple[bool, bool]]:
    """The clip [lo, hi] as integers of ``fmt`` (nearest, saturating) and, per side, whether that is the clip itself
    (it fits ``fmt``) rather than the format's limit (then saturating there is an overflow)."""
    (lo_i, hi_i), _ = fmt.quantise([lo, hi], "nearest")
    fits = [fmt.quantise([v], "nearest")[1] == 0 for v in (lo, hi)]
    return int(lo_i), int(hi_i), (fits[0], fits[1])


def quantise_mlp(spec: MlpSpec, observations: np.ndarray | None = None, *, in_width: int = 16,
                 weight_width: int = 16, act_width: int = 16, table_bits: int = 10, table_range: float = 4.0,
                 table_width: int = 16, margin_bits: int = 1, rounding: Rounding = "nearest",
                 overrides: Mapping[str, FixedFormat] | None = None, n_random: int = 4096,
                 seed: int = 0) -> QuantisedMlp:
    """Per-stage fixed-point formats for ``spec`` from the ranges its signals take on ``observations``.

    :param observations: raw observations (N, n_obs), e.g. from logged episodes; ``None``: ``n_random`` draws
        from N(mean, std) of the VecNormalize statistics (an error when the policy has none).
    :param in_width, weight_width, act_width: bits of the raw input, of every weight, of every stage output.
    :param table_bits, table_range: tanh/squash ROM address bits and input range ±table_range.
    :param table_width: bits of a tanh/squash table entry.
    :param margin_bits: headroom bits above the observed range of inputs and stage outputs.
    :param overrides: formats by signal name: ``"input"``, ``"<stage>.weight"``, ``"<stage>.out"`` (stages are
        ``norm``, ``dense0``, ``dense1``, …).
    :raises ValueError: a signal that needs more bits than allowed, constants too wide, bad arguments.
    """
    overrides = dict(overrides or {})
    for key, value in (("in_width", in_width), ("weight_width", weight_width), ("act_width", act_width),
                       ("table_width", table_width)):
        if not (isinstance(value, int) and 2 <= value <= MAX_CONST_BITS):
            raise ValueError(f"{key} must be an int in 2..{MAX_CONST_BITS}, got {value!r}")
    if not (isinstance(table_bits, int) and 4 <= table_bits <= 16):
        raise ValueError(f"table_bits must be an int in 4..16, got {table_bits!r}")
    check_rounding(rounding)
    if observations is None:
        if spec.obs_mean is None:
            raise ValueError("the policy has no observation statistics: give observations (N, n_obs) for the "
                             "range analysis")
        rng = np.random.default_rng(seed)
        observations = rng.normal(spec.obs_mean, spec.obs_std, (n_random, spec.n_obs))
    obs = np.asarray(observations, dtype=np.float64)
    if obs.ndim != 2 or obs.shape[1] != spec.n_obs or obs.shape[0] < 1 or not np.all(np.isfinite(obs)):
        raise ValueError(f"observations must be finite, of shape (N, {spec.n_obs}); got {obs.shape}")
    in_fmt = overrides.get("input") or _act_format(float(obs.min()), float(obs.max()), in_width, margin_bits,
                                                   "input", {})
    layers: list[QLayer] = []
    fmt = in_fmt
    x = obs
    if spec.obs_mean is not None:
        name = "norm"
        w = 1.0 / spec.obs_std
        b = -spec.obs_mean / spec.obs_std
        w_fmt = _weight_format(w, weight_width, name, overrides)
        c = spec.clip_obs
        y = spec.normalise(obs)
        out_fmt = _act_format(min(float(y.min()), -c), max(float(y.max()), c), act_width, margin_bits, name,
                              overrides)
        lo, hi, law = _clip_bounds(out_fmt, -c, c)
        layer = QLayer(name, _quantise_weights(w, w_fmt, name), _bias_ints(b, fmt.frac + w_fmt.frac, name), fmt,
                       w_fmt, out_fmt, lo, hi, "clip", diagonal=True, law_bounds=law)
        layers.append(layer)
        fmt, x = out_fmt, y
    addr = FixedFormat(table_bits, table_bits - 1 - math.ceil(math.log2(table_range)))
    for idx, sl in enumerate(spec.layers):
        name = f"dense{idx}"
        last = idx == len(spec.layers) - 1
        if sl.activation not in ACTIVATIONS:
            raise ValueError(f"{name}: unsupported activation {sl.activation!r}; accepted: {', '.join(ACTIVATIONS)}")
        w_fmt = _weight_format(sl.weight, weight_width, name, overrides)
        pre = x @ sl.weight.T + sl.bias
        table = table_fmt = None
        if last and spec.output == "squash":
            lo_a, hi_a = spec.action_low, spec.action_high
            if np.ptp(lo_a) or np.ptp(hi_a):
                raise ValueError(f"{name}: the output squash needs the same action bounds on every output (one "
                                 f"ROM); got low={lo_a.tolist()}, high={hi_a.tolist()}")
            lo_v, hi_v = float(lo_a[0]), float(hi_a[0])
            out_fmt = overrides.get(f"{name}.out", addr)
            table_fmt = width_format(lo_v, hi_v, table_width, 0)
            table = _table(lambda v, lo_v=lo_v, hi_v=hi_v: lo_v + (np.tanh(v) + 1.0) * 0.5 * (hi_v - lo_v),
                           out_fmt, table_fmt, name)
            lo, hi, act, law = out_fmt.min_int, out_fmt.max_int, "squash", (True, True)
            y = spec.forward(obs)
        elif sl.activation == "tanh":
            out_fmt = overrides.get(f"{name}.out", addr)
            table_fmt = FixedFormat(table_width, table_width - 2)
            table = _table(np.tanh, out_fmt, table_fmt, name)
            lo, hi, act, law = out_fmt.min_int, out_fmt.max_int, "tanh", (True, True)
            y = np.tanh(pre)
        elif last:  # PPO: clip to the action box
            a_lo, a_hi = spec.action_low, spec.action_high
            out_fmt = _act_format(float(min(np.min(a_lo), 0.0)), float(max(np.max(a_hi), 0.0)), act_width,
                                  margin_bits, name, overrides)
            if np.ptp(a_lo) or np.ptp(a_hi):
                raise ValueError(f"{name}: the output clip needs the same action bounds on every output; got "
                                 f"low={a_lo.tolist()}, high={a_hi.tolist()}")
            lo, hi, law = _clip_bounds(out_fmt, float(np.min(a_lo)), float(np.max(a_hi)))
            act = "clip"
            y = np.clip(pre, a_lo, a_hi)
        else:
            y = np.maximum(pre, 0.0) if sl.activation == "relu" else pre
            out_fmt = _act_format(float(y.min()), float(y.max()), act_width, margin_bits, name, overrides)
            lo = 0 if sl.activation == "relu" else out_fmt.min_int
            hi, act, law = out_fmt.max_int, sl.activation, (sl.activation == "relu", False)
        layer = QLayer(name, _quantise_weights(sl.weight, w_fmt, name),
                       _bias_ints(sl.bias, fmt.frac + w_fmt.frac, name), fmt, w_fmt, out_fmt, int(lo), int(hi), act,
                       table=table, table_fmt=table_fmt, law_bounds=law)
        if layer.acc_width > INT64_SAFE_BITS:
            raise ValueError(f"{name}: the accumulator needs {layer.acc_width} bits (> {INT64_SAFE_BITS}); narrow the "
                             "formats")
        layers.append(layer)
        fmt, x = layer.result_fmt, y
    params = dict(in_width=in_width, weight_width=weight_width, act_width=act_width, table_bits=table_bits,
                  table_range=table_range, table_width=table_width, margin_bits=margin_bits, rounding=rounding,
                  overrides={k: str(v) for k, v in overrides.items()}, range_samples=int(obs.shape[0]))
    return QuantisedMlp(spec, in_fmt, layers, rounding, params)


# -- golden model ----------------------------------------------------------------------------------------------
def _golden_stage(layer: QLayer, x: np.ndarray, rounding: Rounding) -> tuple[np.ndarray, np.ndarray]:
    """One stage on input integers ``x`` (N, n_in): (output integers (N, n_out), (N, n_out) bool: saturated at a
    bound that is not the law's, :attr:`QLayer.law_bounds`)."""
    x = np.asarray(x, dtype=np.int64)
    acc = x * layer.weight + layer.bias if layer.diagonal else x @ layer.weight.T + layer.bias
    y = shift_right(acc, layer.acc_frac - layer.out_fmt.frac, rounding)
    law_lo, law_hi = layer.law_bounds
    over = np.zeros(y.shape, dtype=bool)
    if not law_lo:
        over |= y < layer.lo
    if not law_hi:
        over |= y > layer.hi
    y, _ = clip_ints(y, layer.lo, layer.hi)
    if layer.table is not None:
        y = layer.table[y - layer.out_fmt.min_int]
    return y.astype(np.int64), over


def golden_layer(layer: QLayer, x: np.ndarray, rounding: Rounding) -> tuple[np.ndarray, int]:
    """One stage on input integers ``x`` (N, n_in): (output integers (N, n_out), number of outputs saturated at a
    bound that is not the law's own, :attr:`QLayer.law_bounds`)."""
    y, over = _golden_stage(layer, x, rounding)
    return y, int(np.count_nonzero(over))


def golden_mlp(qmlp: QuantisedMlp, obs_ints: np.ndarray, *, trace: bool = False):
    """The bit-exact integer model: input integers (N, n_obs) of ``qmlp.in_fmt`` → output integers (N, n_act) of
    ``qmlp.out_fmt``.

    With ``trace``, also ``{"outputs": [per stage], "overflows": [per stage: outputs saturated],
    "overflow_per_sample": (N,) bool}``: a sample overflows when some stage saturated one of its outputs at a bound
    that is not the law's (:attr:`QLayer.law_bounds`), the generated design's ``overflow`` port."""
    x = np.asarray(obs_ints, dtype=np.int64)
    if x.ndim != 2 or x.shape[1] != qmlp.spec.n_obs:
        raise ValueError(f"obs_ints must have shape (N, {qmlp.spec.n_obs}), got {x.shape}")
    if x.size and (x.min() < qmlp.in_fmt.min_int or x.max() > qmlp.in_fmt.max_int):
        raise ValueError(f"obs_ints outside the input format {qmlp.in_fmt}")
    outs, overs = [], []
    per_sample = np.zeros(x.shape[0], dtype=bool)
    for layer in qmlp.layers:
        x, over = _golden_stage(layer, x, qmlp.rounding)
        outs.append(x)
        overs.append(int(np.count_nonzero(over)))
        per_sample |= over.any(axis=1)
    if trace:
        return x, {"outputs": outs, "overflows": overs, "overflow_per_sample": per_sample}
    return x


# -- VHDL ------------------------------------------------------------------------------------------------------
@dataclasses.dataclass
class LayerSchedule:
    """One stage at a reuse factor: weight products, multipliers, cycles (products per multiplier), latency
    (clock cycles, :func:`layer_latency`) and MULT18X18 blocks per multiplier."""

    name: str
    products: int
    multipliers: int
    cycles: int
    latency: int
    dsp_per_multiplier: int


@dataclasses.dataclass
class EmittedMlp:
    """What :func:`emit_mlp_vhdl` wrote: the file, its entity, the schedule, latency (cycles) and resources."""

    path: Path
    entity: str
    reuse: int
    schedule: list[LayerSchedule]
    latency: int
    multipliers: int
    dsp_blocks: int
    rom_bits: int


def layer_latency(cycles: int, layer: QLayer) -> int:
    """Clock cycles one stage adds to the latency: its ``cycles`` products per multiplier, the
    :data:`MAC_PIPELINE` registers of the last one, re-align, saturation compare and select; with a table, one
    ROM address per output plus the read and the write of the last."""
    return cycles + MAC_PIPELINE + 3 + (layer.n_out + 2 if layer.table is not None else 0)


def _dsp_per_multiplier(layer: QLayer) -> int:
    """MULT18X18 blocks of one of the stage's multipliers (input × weight), :func:`~armbench.hdl.vhdl.dsp_blocks`."""
    return dsp_blocks(layer.in_fmt.width, layer.w_fmt.width)


def schedule_mlp(qmlp: QuantisedMlp, reuse: int) -> list[LayerSchedule]:
    """Multipliers, cycles and latency of every stage at reuse factor ``reuse``.

    :raises ValueError: when the design needs more MULT18X18 blocks than the LFE5U-45F has (names the stages).
    """
    if not (isinstance(reuse, int) and reuse >= 1):
        raise ValueError(f"reuse must be an int ≥ 1, got {reuse!r}")
    out = []
    for layer in qmlp.layers:
        p = len(layer.products())
        m = _multipliers(p, layer.n_out, reuse)
        c = max(1, math.ceil(p / m))
        out.append(LayerSchedule(layer.name, p, m, c, layer_latency(c, layer), _dsp_per_multiplier(layer)))
    total = sum(s.multipliers * s.dsp_per_multiplier for s in out)
    if total > ECP5_45F_MULTIPLIERS:
        detail = ", ".join(f"{s.name}: {s.multipliers * s.dsp_per_multiplier}" for s in out)
        worst = max(out, key=lambda s: s.multipliers * s.dsp_per_multiplier)
        raise ValueError(f"reuse={reuse} needs {total} MULT18X18 blocks ({detail}) but the device has "
                         f"{ECP5_45F_MULTIPLIERS}; the largest is layer {worst.name} with "
                         f"{worst.multipliers * worst.dsp_per_multiplier} ({worst.products} products): raise reuse "
                         f"to at least {_min_reuse(qmlp, ECP5_45F_MULTIPLIERS)}")
    return out


def _multipliers(products: int, n_out: int, reuse: int) -> int:
    """ceil(products/reuse) rounded up to a divisor or a multiple of ``n_out``: then multiplier i only ever feeds
    the accumulators j ≡ i (mod m) (or always the same one), so no accumulator needs a multiplexer of products."""
    m = max(1, math.ceil(products / reuse))
    while not (n_out % m == 0 or m % n_out == 0):
        m += 1
    return m


def _min_reuse(qmlp: QuantisedMlp, budget: int) -> int:
    """The smallest reuse factor whose multipliers need at most ``budget`` MULT18X18 blocks (2^16 at most)."""
    for r in range(1, 1 << 16):
        need = sum(_multipliers(len(layer.products()), layer.n_out, r) * _dsp_per_multiplier(layer)
                   for layer in qmlp.layers)
        if need <= budget:
            return r
    return 1 << 16


def _int_list(values: list[int], indent: str = "    ") -> str:
    """A VHDL aggregate body of integers, 16 per line (``0 => v`` for a single value)."""
    if len(values) == 1:
        return f"{indent}0 => {values[0]}"
    chunks = [", ".join(str(v) for v in values[i:i + 16]) for i in range(0, len(values), 16)]
    return indent + (",\n" + indent).join(chunks)


@dataclasses.dataclass
class _Placement:
    """Which product multiplier i computes at cycle t, and how its inputs and accumulators are selected."""

    weights: list[list[int]]  # [i][t]: the weight (0 in an idle slot)
    inputs: list[list[int]]  # [i][t]: the input index k
    targets: list[list[int]]  # [i]: the accumulators multiplier i ever adds into
    k_groups: list[tuple[int, ...]]  # distinct input-index sequences: one ROM and one operand select each
    s_groups: list[tuple[int, ...]]  # distinct accumulator-select sequences (multipliers with several targets)
    gk: list[int]  # [i]: multiplier i's input-index group
    gs: list[int | None]  # [i]: its accumulator-select group (None: a single accumulator)


def _place_products(layer: QLayer, m: int, c: int) -> _Placement:
    """Product p (input-major, :meth:`QLayer.products`) on multiplier p mod m at cycle p // m."""
    W = [[0] * c for _ in range(m)]
    K = [[0] * c for _ in range(m)]
    J = [[0] * c for _ in range(m)]
    active = [[False] * c for _ in range(m)]
    for p, (j, k, w) in enumerate(layer.products()):
        t, i = divmod(p, m)
        W[i][t], K[i][t], J[i][t] = w, k, j
        active[i][t] = True
    targets = []  # accumulators each multiplier ever adds into; idle slots (weight 0) keep the first
    for i in range(m):
        seen = [J[i][t] for t in range(c) if active[i][t]]
        first = seen[0] if seen else 0
        for t in range(c):
            if not active[i][t]:
                J[i][t] = first
        targets.append(sorted(set(seen)) or [first])
    sel = [tuple(targets[i].index(J[i][t]) for t in range(c)) for i in range(m)]
    k_groups = list(dict.fromkeys(tuple(K[i]) for i in range(m)))
    s_groups = list(dict.fromkeys(sel[i] for i in range(m) if len(targets[i]) > 1))
    gk = [k_groups.index(tuple(K[i])) for i in range(m)]
    gs = [s_groups.index(sel[i]) if len(targets[i]) > 1 else None for i in range(m)]
    return _Placement(W, K, targets, k_groups, s_groups, gk, gs)


class _LayerVhdl:
    """The VHDL of stage ``li``: a pipeline that reads the weights from one block-RAM ROM.

    Edge 0 is the one that samples ``go``; the counter ``t`` equals the edge number after it. Product t (weights
    and input index of multiplier i at ROM address t, t < C) moves through :data:`MAC_PIPELINE` registers: the
    ROM word (read synchronously, so Yosys maps it to block RAM), the selected input and the weight, the same
    once more (routing to the MULT18X18D), the product, the product once more; it is accumulated at edge t + 5.
    Then re-align (edge C + 5), saturation compares (C + 6), saturation select (C + 7); with a table, one ROM
    address per output (edges C + 8 + u), the read (C + 9 + u) and the write (C + 10 + u).

    Overflow: ``<L>_sat`` ORs the saturation flags of the bounds that are not the law's (:attr:`QLayer.law_bounds`);
    they hold from the compare until the stage's next sample, so the last stage's is read on the edge where done
    rises, and every other stage registers it in ``<L>_ov`` at its select edge (no wide OR on that edge).

    Every stage of the pipeline is at most one carry chain or one multiplier deep. Input indices and accumulator
    selects shared by several multipliers are one ROM and one register each. Accumulators, products and
    everything indexed by a counter are scalar signals or 1-D constants: GHDL 2.0's synthesis crashes on 2-D
    ROMs and on arrays written at a computed index.
    """

    def __init__(self, li: int, layer: QLayer, s: LayerSchedule, rounding: Rounding, last: bool):
        self.li, self.layer, self.schedule, self.rounding, self.last = li, layer, s, rounding, last
        self.m, self.c = s.multipliers, s.cycles
        self.L = f"l{li}"  # the prefix of the stage's names
        self.x = "x_in" if li == 0 else f"l{li - 1}_y"  # its input vector
        self.go = "go" if li == 0 else f"l{li - 1}_fin"  # its start pulse
        self.end = s.latency - 1  # the edge that sets fin
        self.iw, self.ww, self.ow = layer.in_fmt.width, layer.w_fmt.width, layer.out_fmt.width
        self.pw = self.iw + self.ww  # product width
        self.aw = max(layer.acc_width, self.pw + 1)  # accumulator width
        self.shift = layer.acc_frac - layer.out_fmt.frac
        self.rw = max(self.aw + 1 + max(0, -self.shift), self.ow + 1)  # the re-aligned value before saturation
        self.word = -(-self.m * self.ww // 4) * 4  # ROM word: the m weights of one cycle, multiplier 0 in the low bits
        self.place = _place_products(layer, self.m, self.c)

    @property
    def can_overflow(self) -> bool:
        """Whether a bound of the stage is not the law's (so it has overflow logic)."""
        return not all(self.layer.law_bounds)

    @property
    def overflow_flag(self) -> str | None:
        """The ``std_logic`` this stage contributes to the sample's ``overflow`` on the edge where done rises, or
        None when it cannot overflow."""
        if not self.can_overflow:
            return None
        return f"{self.L}_sat" if self.last else f"{self.L}_ov"

    def overflow_lines(self) -> list[str]:
        """The concurrent OR of the saturation flags that are overflows (none when every bound is the law's)."""
        if not self.can_overflow:
            return []
        L = self.L
        terms = [f"{L}_{side} /= ({L}_{side}'range => '0')"
                 for side, law in zip(("lo", "hi"), self.layer.law_bounds, strict=True) if not law]
        return [f"  {L}_sat <= '1' when {' or '.join(terms)} else '0';"]

    def weight_rom(self) -> str:
        """The weight ROM's aggregate: word t holds every multiplier's weight of cycle t, in hex."""
        mask = (1 << self.ww) - 1
        words = []
        for t in range(self.c):
            v = 0
            for i in range(self.m):
                v |= (self.place.weights[i][t] & mask) << (i * self.ww)
            words.append(f'x"{v:0{self.word // 4}x}"')
        return ("0 => " + words[0]) if self.c == 1 else ",\n    ".join(words)

    def control_declarations(self) -> list[str]:
        """The stage's summary comment, the weight ROM, its address and the control flags."""
        la, L, c = self.layer, self.L, self.c
        table = (f", then a {len(la.table)}-entry {la.activation} ROM of {la.table_fmt}, one output per cycle"
                 if la.table is not None else "")
        decl = [f"  -- stage {self.li} ({la.name}): {la.n_in} -> {la.n_out}, {self.schedule.products} products on "
                f"{self.m} multipliers x {c} cycles; in {la.in_fmt}, weights {la.w_fmt}, acc s{self.aw}.{la.acc_frac}, "
                f"out {la.out_fmt} saturated to [{la.lo}, {la.hi}] (overflow at {_overflow_sides(la)}){table}",
                f"  type {L}_rom_t is array (0 to {c - 1}) of std_logic_vector({self.word - 1} downto 0);",
                f"  -- weights: word t holds multiplier i's weight of cycle t in bits {self.ww}*i+{self.ww - 1} downto "
                f"{self.ww}*i",
                f"  constant {L}_WROM : {L}_rom_t := (\n    {self.weight_rom()});",
                f"  signal {L}_a : natural range 0 to {c - 1} := 0;  -- ROM address",
                f"  signal {L}_t : natural range 0 to {self.end} := 0;",
                f"  signal {L}_busy, {L}_fin, {L}_acc_on, {L}_realign, {L}_compare, {L}_select : std_logic := '0';",
                f"  signal {L}_w : std_logic_vector({self.word - 1} downto 0);"]
        if self.can_overflow:
            decl.append(f"  signal {L}_sat{'' if self.last else f', {L}_ov'} : std_logic;  -- saturated at a bound "
                        "that is not the law's")
        return decl

    def operand_declarations(self) -> list[str]:
        """The input-index and accumulator-select ROMs with their registers, and each multiplier's registers."""
        L, c = self.L, self.c
        decl = []
        for g, seq in enumerate(self.place.k_groups):
            decl += [f"  constant {L}_KROM{g} : int_1d(0 to {c - 1}) := ({_int_list(list(seq), indent='')});",
                     f"  signal {L}_k{g} : natural range 0 to {self.layer.n_in - 1};",
                     f"  signal {L}_xs{g}, {L}_xb{g} : signed({self.iw - 1} downto 0) := (others => '0');"]
        for g, seq in enumerate(self.place.s_groups):
            decl += [f"  constant {L}_SROM{g} : int_1d(0 to {c - 1}) := ({_int_list(list(seq), indent='')});"]
            decl += [f"  signal {L}_s{g}_{d} : natural range 0 to {max(seq)};" for d in range(MAC_PIPELINE)]
        for i in range(self.m):
            decl += [f"  signal {L}_wa{i}, {L}_wb{i} : signed({self.ww - 1} downto 0) := (others => '0');",
                     f"  signal {L}_prod{i}, {L}_p2_{i} : signed({self.pw - 1} downto 0) := (others => '0');"]
        return decl

    def result_declarations(self) -> list[str]:
        """Accumulators, re-aligned values, saturation flags, the outputs, and the table with its address."""
        la, L, n_out = self.layer, self.L, self.layer.n_out
        decl = [f"  signal {L}_acc{j} : signed({self.aw - 1} downto 0);" for j in range(n_out)]
        decl += [f"  signal {L}_r{j} : signed({self.rw - 1} downto 0);" for j in range(n_out)]
        decl += [f"  signal {L}_r2_{j} : signed({self.ow - 1} downto 0);" for j in range(n_out)]
        decl += [f"  signal {L}_hi, {L}_lo : std_logic_vector(0 to {n_out - 1});",
                 f"  type {L}_y_t is array (0 to {n_out - 1}) of signed({la.result_fmt.width - 1} downto 0);",
                 f"  signal {L}_y : {L}_y_t := (others => (others => '0'));"]
        if la.table is not None:
            decl += [f"  type {L}_q_t is array (0 to {n_out - 1}) of signed({self.ow - 1} downto 0);",
                     f"  signal {L}_q : {L}_q_t;",
                     f"  signal {L}_ta : unsigned({self.ow - 1} downto 0) := (others => '0');  -- table address: "
                     f"q - min = q with its sign bit inverted",
                     f"  signal {L}_tv : signed({la.table_fmt.width - 1} downto 0);",
                     f"  constant {L}_TAB : int_1d(0 to {len(la.table) - 1}) := (\n"
                     f"{_int_list([int(v) for v in la.table])});"]
        return decl

    def declarations(self) -> str:
        """Every declaration of the stage."""
        return "\n".join(self.control_declarations() + self.operand_declarations() + self.result_declarations())

    def product_pipeline(self) -> list[str]:
        """ROM word, input select and weight (twice), product (twice): one new product per multiplier per edge."""
        L = self.L
        pipe = [f"      {L}_w <= {L}_WROM({L}_a);  -- synchronous read: block RAM"]
        for g in range(len(self.place.k_groups)):
            pipe += [f"      {L}_k{g} <= {L}_KROM{g}({L}_a);",
                     f"      {L}_xs{g} <= {self.x}({L}_k{g});",
                     f"      {L}_xb{g} <= {L}_xs{g};"]
        for g in range(len(self.place.s_groups)):
            pipe.append(f"      {L}_s{g}_0 <= {L}_SROM{g}({L}_a);")
            pipe += [f"      {L}_s{g}_{d} <= {L}_s{g}_{d - 1};" for d in range(1, MAC_PIPELINE)]
        ww = self.ww
        for i in range(self.m):
            pipe += [f"      {L}_wa{i} <= signed({L}_w({ww * i + ww - 1} downto {ww * i}));",
                     f"      {L}_wb{i} <= {L}_wa{i};",
                     f"      {L}_prod{i} <= {L}_wb{i} * {L}_xb{self.place.gk[i]};",
                     f"      {L}_p2_{i} <= {L}_prod{i};"]
        return pipe

    def accumulate(self) -> list[str]:
        """Each accumulator adds the products of the multipliers that feed it (by their pipelined select)."""
        L, place = self.L, self.place
        acc = []
        for j in range(self.layer.n_out):
            terms = [(i, place.targets[i].index(j)) for i in range(self.m) if j in place.targets[i]]
            acc.append(f"          v := {L}_acc{j};")
            for i, u in terms:
                add = f"v := v + {L}_p2_{i};"
                acc.append(f"          if {L}_s{place.gs[i]}_{MAC_PIPELINE - 1} = {u} then {add} end if;"
                           if place.gs[i] is not None else f"          {add}")
            acc.append(f"          {L}_acc{j} <= v;")
        return acc

    def realign(self) -> list[str]:
        """The accumulators shifted to the output's fraction bits (rounded half up for "nearest")."""
        L, shift, rw = self.L, self.shift, self.rw
        half = f" + to_signed({1 << (shift - 1)}, {rw})" if shift > 0 and self.rounding == "nearest" else ""
        lines = []
        for j in range(self.layer.n_out):
            value = (f"shift_right(resize({L}_acc{j}, {rw}){half}, {shift})" if shift > 0
                     else f"shift_left(resize({L}_acc{j}, {rw}), {-shift})")
            lines.append(f"        if {L}_realign = '1' then {L}_r{j} <= {value}; end if;")
        return lines

    def saturation_compare(self) -> list[str]:
        """The compares with the saturation bounds, and the value narrowed to the output width."""
        L, la = self.L, self.layer
        lines = []
        for j in range(la.n_out):
            lines += [f"          {L}_hi({j}) <= '1' when {L}_r{j} > {la.hi} else '0';",
                      f"          {L}_lo({j}) <= '1' when {L}_r{j} < {la.lo} else '0';",
                      f"          {L}_r2_{j} <= resize({L}_r{j}, {self.ow});"]
        return lines

    def saturation_select(self) -> list[str]:
        """The saturated outputs (into the table's addresses when the stage has one)."""
        L, la, ow = self.L, self.layer, self.ow
        dest = f"{L}_q" if la.table is not None else f"{L}_y"
        return [f"          if {L}_hi({j}) = '1' then {dest}({j}) <= to_signed({la.hi}, {ow}); "
                f"elsif {L}_lo({j}) = '1' then {dest}({j}) <= to_signed({la.lo}, {ow}); "
                f"else {dest}({j}) <= {L}_r2_{j}; end if;" for j in range(la.n_out)]

    def table_lookup(self) -> str:
        """The table's synchronous read and, one output per cycle after the select, its address and write."""
        la = self.layer
        if la.table is None:
            return ""
        L, ow = self.L, self.ow
        t_sel = self.c + MAC_PIPELINE + 2  # the edge of the saturation select
        addr = "\n".join(f"        if {L}_t = {t_sel + 1 + u} then {L}_ta <= unsigned(not {L}_q({u})({ow - 1}) & "
                         f"{L}_q({u})({ow - 2} downto 0)); end if;" for u in range(la.n_out))
        write = "\n".join(f"        if {L}_t = {t_sel + 3 + u} then {L}_y({u}) <= {L}_tv; end if;"
                          for u in range(la.n_out))
        return (f"      {L}_tv <= to_signed({L}_TAB(to_integer({L}_ta)), {la.table_fmt.width});  "
                f"-- synchronous read\n      if {L}_busy = '1' then\n{addr}\n{write}\n      end if;\n")

    def process(self) -> str:
        """The stage's clocked process: the product pipeline, the counter and flags, accumulate, re-align,
        saturate, the table."""
        L, c, go, end, nl = self.L, self.c, self.go, self.end, "\n"
        biases = nl.join(f'        {L}_acc{j} <= "{bit_string(int(b), self.aw)}";'
                         for j, b in enumerate(self.layer.bias))
        resets = [f"        {L}_{flag} <= '0';" for flag in ("busy", "acc_on", "compare", "select")]
        resets += [f"        {L}_a <= 0;", f"        {L}_t <= 0;"]
        if self.last:  # no stale result on the outputs
            resets.append(f"        {L}_y <= (others => (others => '0'));")
        store_ov = []
        if self.can_overflow and not self.last:
            resets.append(f"        {L}_ov <= '0';")
            store_ov.append(f"          {L}_ov <= {L}_sat;")
        return f"""  -- stage {self.li}: edge 0 samples {go} (acc := bias); product t enters at edge t and is \
accumulated at edge
  -- t + {MAC_PIPELINE} (t < {c}); re-align at edge {c + MAC_PIPELINE}, saturation compare {c + MAC_PIPELINE + 1}, \
select {c + MAC_PIPELINE + 2}{'; table reads' if self.layer.table is not None else ''}; fin at edge {end}.
  {L}_proc : process (clk)
    variable v : signed({self.aw - 1} downto 0);
  begin
    if rising_edge(clk) then
      if {go} = '1' or {L}_busy = '1' then  -- the product pipeline (held while idle)
{nl.join("  " + p for p in self.product_pipeline())}
      end if;
{self.table_lookup()}      {L}_fin <= '0';
      {L}_realign <= '0';
      {L}_compare <= {L}_realign;
      {L}_select <= {L}_compare;
      if rst = '1' then
{nl.join(resets)}
      elsif {go} = '1' then
{biases}
        {L}_busy <= '1';
        {L}_t <= 1;
        {L}_a <= {1 if c > 1 else 0};
      elsif {L}_busy = '1' then
        if {L}_t < {end} then {L}_t <= {L}_t + 1; end if;
        if {L}_t < {c - 1} then {L}_a <= {L}_a + 1; else {L}_a <= 0; end if;
        if {L}_t = {MAC_PIPELINE - 1} then {L}_acc_on <= '1'; end if;
        if {L}_t = {c + MAC_PIPELINE - 1} then {L}_acc_on <= '0'; {L}_realign <= '1'; end if;
        if {L}_acc_on = '1' then
{nl.join(self.accumulate())}
        end if;
{nl.join(self.realign())}
        if {L}_compare = '1' then
{nl.join(self.saturation_compare())}
        end if;
        if {L}_select = '1' then
{nl.join(self.saturation_select() + store_ov)}
        end if;
        if {L}_t = {end} then
          {L}_fin <= '1';
          {L}_busy <= '0';
          {L}_t <= 0;
        end if;
      end if;
    end if;
  end process;
"""


def _mlp_header(qmlp: QuantisedMlp, reuse: int, sched: list[LayerSchedule], latency: int, mults: int, dsp: int,
                rom_bits: int) -> str:
    """The comment header: generator, the policy, parameters, formats, stages, latency, resources (no date: the
    same design gives the same text)."""
    spec = qmlp.spec
    stages = "\n".join(
        f"--   {la.name:7s} {la.n_in:4d} -> {la.n_out:4d}  {la.activation:8s} in {str(la.in_fmt):8s} "
        f"w {str(la.w_fmt):8s} out {str(la.out_fmt):8s}{' rom ' + str(la.table_fmt) if la.table is not None else ''}"
        f"  products {s.products:5d}  multipliers {s.multipliers:3d}  cycles {s.cycles:4d}  latency {s.latency:4d}"
        f"  overflow at {_overflow_sides(la)}"
        for la, s in zip(qmlp.layers, sched, strict=True))
    return f"""-- Generated by armbench.hdl.mlp.emit_mlp_vhdl: do not edit; re-run the generator.
-- Policy: {spec.algorithm} from {spec.source or '(in memory)'}; {spec.n_obs} observations -> {spec.n_act} actions,
--   output {spec.output} to [{float(np.min(spec.action_low)):g}, {float(np.max(spec.action_high)):g}].
-- Parameters: reuse = {reuse}, rounding = {qmlp.rounding}, {qmlp.params}
-- Formats sN.F: N-bit two's complement with F fraction bits (value = integer * 2^-F). Input obs_i: {qmlp.in_fmt};
--   output act_j: {qmlp.out_fmt}. Overflow saturates; the accumulators never overflow (sized for any input).
-- Stages:
{stages}
-- Latency: {latency} clock cycles from the rising edge that samples start = '1' to the edge after which done = '1'
--   (one cycle) and act_j hold the result (until the next done).
-- One sample in flight at a time: a start fewer than {latency + 1} cycles after the last accepted one (up to and
--   including the edge where done rises) is ignored: the inputs are not sampled, the sample in flight is not
--   disturbed, and missed_count counts it. A start in the done cycle is accepted: at most one sample per
--   {latency + 1} cycles. rst (synchronous, active high) returns the control (the run flags and every stage's
--   counter), the outputs (act_j = 0, done) and the status registers to their reset values: the sample in flight
--   is dropped (it never raises done) and the next start works normally; the datapath registers keep values that
--   the next sample overwrites before it reads them.
-- Status: overflow (changes with done): some stage of that sample saturated an output at a bound that is not the
--   law's own (golden_mlp's overflow_per_sample; "overflow at" above): a ReLU layer's upper bound, either bound of
--   an identity hidden layer, a clip bound that does not fit its stage's format; never a ReLU's zero, the
--   VecNormalize clip at +-clip_obs, the PPO action clip or a tanh/squash table's address range, which are the
--   policy's own limits. overflow_count (such samples since reset) and missed_count (starts ignored while a sample
--   was in flight): unsigned, {COUNTER_BITS} bits, saturating at all ones.
-- Resources (estimate): {mults} multipliers ({dsp} MULT18X18 blocks), {rom_bits} bits of weight/table ROM.
"""


def _overflow_sides(layer: QLayer) -> str:
    """The bounds at which saturating is an overflow: "lo", "hi", "lo and hi" or "none"."""
    sides = [name for name, law in zip(("lo", "hi"), layer.law_bounds, strict=True) if not law]
    return " and ".join(sides) or "none"


def _mlp_design(qmlp: QuantisedMlp, layers: list[_LayerVhdl]) -> str:
    """The entity (clk, rst, start, done, obs_<i>, act_<j>, the status ports) and its architecture: input
    registers, run flag and status, then the stages one after the other."""
    n_in, n_out = qmlp.spec.n_obs, qmlp.spec.n_act
    iw, ow = qmlp.in_fmt.width, qmlp.out_fmt.width
    last, nl = layers[-1], "\n"
    ports = ";\n".join([f"    obs_{i} : in signed({iw - 1} downto 0)" for i in range(n_in)]
                       + [f"    act_{j} : out signed({ow - 1} downto 0)" for j in range(n_out)])
    flags = [la.overflow_flag for la in layers if la.overflow_flag is not None]
    status = status_update_lines("start = '1' and busy = '1'", f"{last.L}_busy = '1' and {last.L}_t = {last.end}",
                                 " or ".join(flags) or "'0'")
    return f"""library ieee;
use ieee.std_logic_1164.all;
use ieee.numeric_std.all;

entity {MLP_ENTITY} is
  port (
    clk : in std_logic;
    rst : in std_logic;
    start : in std_logic;
    done : out std_logic;
    overflow : out std_logic;
    overflow_count : out unsigned({COUNTER_BITS - 1} downto 0);
    missed_count : out unsigned({COUNTER_BITS - 1} downto 0);
{ports}
  );
end entity;

architecture rtl of {MLP_ENTITY} is
  type int_1d is array (natural range <>) of integer;
  type x_in_t is array (0 to {n_in - 1}) of signed({iw - 1} downto 0);
  signal x_in : x_in_t := (others => (others => '0'));
  signal go : std_logic := '0';
  signal running : std_logic := '0';
  signal busy, accept : std_logic;  -- a sample in flight (not in its done cycle); a start that starts one
{nl.join(status_signal_lines())}
{nl.join(layer.declarations() for layer in layers)}
begin
  busy <= running and not {last.L}_fin;
  accept <= start and not busy;
{nl.join(line for layer in layers for line in layer.overflow_lines())}
  -- input registers, the run flag and the status (a start is ignored while a sample is in flight, accepted in the
  -- done cycle)
  ctrl : process (clk)
  begin
    if rising_edge(clk) then
      go <= '0';
      if rst = '1' then
        running <= '0';
{nl.join(status_reset_lines())}
      else
        if accept = '1' then
{nl.join(f"          x_in({i}) <= obs_{i};" for i in range(n_in))}
          go <= '1';
          running <= '1';
        elsif {last.L}_fin = '1' then
          running <= '0';
        end if;
{nl.join(status)}
      end if;
    end if;
  end process;

{nl.join(layer.process() for layer in layers)}
  done <= {last.L}_fin;
{nl.join(f"  act_{j} <= {last.L}_y({j});" for j in range(n_out))}
  overflow <= overflow_r;
  overflow_count <= overflow_cnt;
  missed_count <= missed_cnt;
end architecture;
"""


def emit_mlp_vhdl(qmlp: QuantisedMlp, reuse: int, out_dir: str | Path) -> EmittedMlp:
    """Write ``<out_dir>/policy_mlp.vhd`` (VHDL-2008, numeric_std only) for ``qmlp`` at reuse factor ``reuse``.

    Ports: ``clk``, ``rst`` (synchronous, active high: drops the sample in flight, outputs and status to 0),
    ``start`` (accepted when no sample is in flight or in the done cycle: registers ``obs_<i>``, signed,
    ``qmlp.in_fmt``; ignored otherwise and counted in ``missed_count``), ``done`` (one-cycle pulse; ``act_<j>``,
    signed ``qmlp.out_fmt``, valid from then until the next ``done``), ``overflow`` (with ``done``: the sample's
    :func:`golden_mlp` ``overflow_per_sample``), ``overflow_count`` and ``missed_count`` (unsigned
    :data:`~armbench.hdl.vhdl.COUNTER_BITS` bits, saturating, since reset). Latency in the header and in the
    returned :class:`EmittedMlp`.

    :raises ValueError: too many multipliers for the device at this reuse (names the layer and the count).
    """
    sched = schedule_mlp(qmlp, reuse)
    latency = sum(s.latency for s in sched)
    rom_bits = sum(s.products * layer.w_fmt.width for layer, s in zip(qmlp.layers, sched, strict=True)) + sum(
        len(la.table) * la.table_fmt.width for la in qmlp.layers if la.table is not None)
    mults = sum(s.multipliers for s in sched)
    dsp = sum(s.multipliers * s.dsp_per_multiplier for s in sched)
    layers = [_LayerVhdl(li, layer, s, qmlp.rounding, li == len(sched) - 1)
              for li, (layer, s) in enumerate(zip(qmlp.layers, sched, strict=True))]
    text = _mlp_header(qmlp, reuse, sched, latency, mults, dsp, rom_bits) + _mlp_design(qmlp, layers)
    path = Path(out_dir) / f"{MLP_ENTITY}.vhd"
    write_text_atomically(path, text)
    return EmittedMlp(path, MLP_ENTITY, reuse, sched, latency, mults, dsp, rom_bits)


def bit_exact_vectors(qmlp: QuantisedMlp, n_random: int, observations: np.ndarray | None = None,
                      seed: int = 0) -> np.ndarray:
    """Input integers (N, n_obs) for a bit-exactness test: every corner case (all inputs at min, max, 0, −1 LSB,
    alternating min/max), one-hot extremes, ``n_random`` uniform draws over the whole input format (which
    saturate the stages) and, when given, the quantised ``observations``."""
    f = qmlp.in_fmt
    n = qmlp.spec.n_obs
    rng = np.random.default_rng(seed)
    rows = [np.full(n, v) for v in (f.min_int, f.max_int, 0, -1, 1)]
    rows += [np.where(np.arange(n) % 2 == 0, f.min_int, f.max_int), np.where(np.arange(n) % 2, f.min_int, f.max_int)]
    for i in range(n):
        for v in (f.min_int, f.max_int):
            r = np.zeros(n, dtype=np.int64)
            r[i] = v
            rows.append(r)
    parts = [np.array(rows, dtype=np.int64), rng.integers(f.min_int, f.max_int + 1, (n_random, n), dtype=np.int64)]
    if observations is not None:
        parts.append(np.asarray(qmlp.quantise_obs(observations)[0], dtype=np.int64))
    return np.concatenate(parts)


def _write_mlp_vectors(path: Path, emitted: EmittedMlp, inputs: np.ndarray, n_act: int,
                       early: Mapping[int, Sequence[int]] | None, reset_at: Mapping[int, int] | None) -> None:
    """The stimuli for :mod:`armbench.hdl.sim.tb_mlp` (too-early starts and mid-run resets as in
    :func:`simulate_mlp_handshake`).

    :raises ValueError: an offset outside 1..latency or twice for one sample, a sample index out of range."""
    from .sim.tb_vectors import CLOCK_NS

    inputs = np.asarray(inputs, dtype=np.int64)
    n, latency = inputs.shape[0], emitted.latency
    early, reset_at = dict(early or {}), dict(reset_at or {})
    bad = [k for k in (*early, *reset_at) if not 0 <= k < n]
    bad += [c for c in (*(c for v in early.values() for c in v), *reset_at.values()) if not 1 <= c <= latency]
    bad += [list(v) for v in early.values() if len(set(v)) != len(v)]
    if bad:
        raise ValueError(f"start and reset offsets must be distinct and in 1..{latency} (the latency), at sample "
                         f"indices in 0..{n - 1}; got {bad}")
    early_arr = np.full((n, max((len(v) for v in early.values()), default=0) or 1), -1, dtype=np.int64)
    reset_arr = np.zeros(n, dtype=np.int64)
    for k, offsets in early.items():
        early_arr[k, :len(offsets)] = sorted(offsets)
    for k, c in reset_at.items():
        reset_arr[k] = c
    np.savez(path, inputs=inputs, latency=latency, period_ns=CLOCK_NS, n_act=n_act, early=early_arr,
             reset_at=reset_arr)


def _run_tb_mlp(emitted: EmittedMlp, inputs: np.ndarray, n_act: int, build_dir: str | Path,
                early: Mapping[int, Sequence[int]] | None = None, reset_at: Mapping[int, int] | None = None):
    """Run :mod:`armbench.hdl.sim.tb_mlp` on ``emitted``: (the simulation result, the results ``.npz`` loaded, or
    None when the test wrote none)."""
    from .sim.runner import run_cocotb

    build_dir = Path(build_dir).resolve()  # the simulator runs in its own directory
    build_dir.mkdir(parents=True, exist_ok=True)
    vectors = build_dir / "mlp_vectors.npz"
    results = build_dir / "mlp_results.npz"
    _write_mlp_vectors(vectors, emitted, inputs, n_act, early, reset_at)
    results.unlink(missing_ok=True)
    res = run_cocotb([emitted.path], emitted.entity, "armbench.hdl.sim.tb_mlp", build_dir / "sim",
                     extra_env={"ARMBENCH_MLP_VECTORS": str(vectors), "ARMBENCH_MLP_RESULTS": str(results)})
    return res, (dict(np.load(results)) if results.exists() else None)


def simulate_mlp(emitted: EmittedMlp, inputs: np.ndarray, n_act: int, build_dir: str | Path) -> np.ndarray:
    """Run the generated VHDL in GHDL (cocotb, :mod:`armbench.hdl.sim.tb_mlp`) on input integers (N, n_obs);
    the output integers (N, n_act) read from the DUT (:func:`simulate_mlp_handshake` also checks the status).

    :raises RuntimeError: GHDL missing, a compile error, or a DUT whose done/latency is wrong (with the log).
    """
    res, results = _run_tb_mlp(emitted, inputs, n_act, build_dir)
    if not res.passed or results is None:
        raise RuntimeError(f"GHDL simulation of {emitted.path} failed:\n{res.log[-4000:]}")
    return results["outputs"]


@dataclasses.dataclass
class MlpRun:
    """A :func:`simulate_mlp_handshake` run: the simulation, and per accepted sample the expected and the read-back
    outputs (N, n_act), ``overflow`` flags (N,) and counters (N, 2: ``overflow_count``, ``missed_count``, read with
    the sample's outputs). ``got*`` are None when the simulation wrote no results."""

    sim: object  # armbench.hdl.sim.runner.SimResult
    expected: np.ndarray
    expected_overflow: np.ndarray
    expected_counts: np.ndarray
    got: np.ndarray | None
    got_overflow: np.ndarray | None
    got_counts: np.ndarray | None

    @property
    def outputs_differing(self) -> int | None:
        return None if self.got is None else int(np.sum(self.got != self.expected))

    @property
    def overflow_differing(self) -> int | None:
        return None if self.got_overflow is None else int(np.sum(self.got_overflow != self.expected_overflow))

    @property
    def counts_differing(self) -> int | None:
        return None if self.got_counts is None else int(np.sum(np.any(self.got_counts != self.expected_counts, 1)))

    @property
    def passed(self) -> bool:
        """The testbench passed (timing, reset values) and outputs, flags and counters all match."""
        return bool(self.sim.passed) and self.outputs_differing == 0 and self.overflow_differing == 0 \
            and self.counts_differing == 0


def simulate_mlp_handshake(qmlp: QuantisedMlp, emitted: EmittedMlp, inputs: np.ndarray, build_dir: str | Path, *,
                           early: Mapping[int, Sequence[int]] | None = None,
                           reset_at: Mapping[int, int] | None = None) -> MlpRun:
    """The generated VHDL in GHDL on input integers (N, n_obs) with its status ports checked against
    :func:`golden_mlp`: outputs, ``overflow`` and both counters after every sample.

    :param early: sample index → offsets (cycles, 1..latency) after its start edge of too-early starts (with the
        inputs bitwise inverted): each must be ignored and counted in ``missed_count``.
    :param reset_at: sample index k → c: before sample k, a sample (inverted inputs) interrupted by ``rst`` for the
        one edge c cycles (1..latency) after its start edge; right after it, outputs, done and the status must be 0,
        it must never raise done, and the counters restart.
    :raises ValueError: bad offsets (the testbench's own failures are in ``MlpRun.sim``).
    """
    want, tr = golden_mlp(qmlp, inputs, trace=True)
    flags = tr["overflow_per_sample"]
    full = (1 << COUNTER_BITS) - 1
    counts = np.zeros((len(flags), 2), dtype=np.int64)
    n_over = n_missed = 0
    for k, flag in enumerate(flags):
        if k in (reset_at or {}):
            n_over = n_missed = 0
        n_over = min(n_over + int(flag), full)
        n_missed = min(n_missed + len((early or {}).get(k, ())), full)
        counts[k] = n_over, n_missed
    res, results = _run_tb_mlp(emitted, inputs, qmlp.spec.n_act, build_dir, early, reset_at)
    got = None if results is None else (results["outputs"], results["overflow"].astype(bool), results["counts"])
    return MlpRun(res, want, flags, counts, *(got or (None, None, None)))


__all__ = ["ECP5_45F_MULTIPLIERS", "MAC_PIPELINE", "MLP_ENTITY", "EmittedMlp", "LayerSchedule", "MlpRun", "QLayer",
           "QuantisedMlp", "bit_exact_vectors", "emit_mlp_vhdl", "golden_layer", "golden_mlp", "layer_latency",
           "quantise_mlp", "schedule_mlp", "simulate_mlp", "simulate_mlp_handshake"]
