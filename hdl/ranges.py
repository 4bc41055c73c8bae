"""Range analysis and fixed-point format assignment of a :class:`~armbench.hdl.dag.Dag`.

Ranges come from the float graph evaluated on logged input samples (:func:`node_ranges`, e.g. from a closed-loop
run of the float controller in its scenario, :func:`log_closed_loop`); :func:`assign_formats` turns them into a
format per node:

- width-driven (default): every signal gets ``width`` bits (inputs ``input_width``, outputs ``output_width``), the
  integer bits its range needs plus ``margin_bits``, and the rest as fraction bits;
- precision-driven (``frac`` given): every signal gets ``frac`` fraction bits and the width its range needs;
- constants get ``const_width`` bits with as many fraction bits as fit; ``delay`` takes its argument's format;
- a ``state`` and its next value share one format: the first of them in build order gets it by its own rule (an
  override of it applies) from the union of their logged ranges and the init, the other takes it;
- ``sign`` is s2.0 (−1, 0, 1); ``select``, like ``clamp``, ``relu``, ``cast``, ``neg`` and ``output``, keeps no
  more fraction bits than its arguments have;
- an ``add``, ``sub`` or ``mul`` whose logged values stay below its operands' rounding (a difference of nearly
  equal terms, a product of a near-zero signal) holds :data:`NOISE_LSBS` times that rounding
  (:func:`rounding_noise`): in fixed point it carries that much, and a format fitted to the float values alone
  would saturate on it;
- ``clamp`` and table ops (:data:`~armbench.hdl.dag.TABLE_FUNCTIONS`) use their static bounds ([lo, hi],
  :data:`~armbench.hdl.dag.TABLE_BOUNDS`), not the log;
- ``overrides``: node label / input or output name / node id → a :class:`FixedFormat` or a width;
- a format wider than ``max_width`` → ``ValueError`` naming the signal.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from .dag import TABLE_BOUNDS, Dag, node_label
from .fixed import FixedFormat, format_for_range

RANGE_FLOOR = 2.0**-12  # a signal that never left 0 in the log is given this magnitude
#: an add, sub or mul gets at least this many LSBs of its operands' rounding (module docstring)
NOISE_LSBS = 4


def node_ranges(dag: Dag, inputs: Mapping[str, object]) -> dict[int, tuple[float, float]]:
    """(min, max) of every node of ``dag`` over the float evaluation on ``inputs`` (input name → (T,) samples)."""
    values = dag.evaluate(inputs, all_nodes=True)
    out = {}
    for k, v in values.items():
        if not np.all(np.isfinite(v)):
            raise ValueError(f"graph {dag.name!r}: node {k} ({dag.nodes[int(k)].op}) is not finite on the log")
        out[int(k)] = (float(np.min(v)), float(np.max(v)))
    return out


def const_format(value: float, width: int) -> FixedFormat:
    """At most ``width`` bits with the most fraction bits that still hold ``value`` (nearest rounding, no
    saturation), trailing zero bits of the quantised value dropped (a narrower multiplier operand)."""
    if value == 0.0:
        return FixedFormat(2, 0)
    frac = width - 1 - (math.floor(math.log2(abs(value))) + 1)
    while FixedFormat(width, frac).quantise(value)[1]:
        frac -= 1
    ints = int(FixedFormat(width, frac).quantise(value)[0])
    zeros = (ints & -ints).bit_length() - 1
    zeros = min(zeros, width - 2)
    return FixedFormat(width - zeros, frac - zeros)


def width_format(lo: float, hi: float, width: int, margin_bits: int) -> FixedFormat:
    """``width`` bits, the integer bits [lo, hi] needs plus ``margin_bits``, the rest fraction bits."""
    if lo == hi == 0.0:  # a signal that is always 0: the floor's magnitude (any fraction would fit 0 itself)
        lo, hi = -RANGE_FLOOR, RANGE_FLOOR
    peak = max(abs(lo), abs(hi), RANGE_FLOOR)
    frac = width - 1 - margin_bits - (math.floor(math.log2(peak)) + 1)
    while format_for_range(lo, hi, frac, margin_bits).width > width:
        frac -= 1
    while format_for_range(lo, hi, frac + 1, margin_bits).width <= width:
        frac += 1
    return FixedFormat(width, frac)


def rounding_noise(dag: Dag, i: int, formats: Mapping[int, FixedFormat],
                   ranges: Mapping[int, tuple[float, float]]) -> float:
    """The magnitude an add, sub or mul node ``i`` takes from its operands' rounding alone, :data:`NOISE_LSBS` ×
    (the larger operand LSB for add/sub; |a|·lsb_b + |b|·lsb_a for a product, |·| the logged peak); 0 otherwise."""
    node = dag.nodes[i]
    if node.op not in ("add", "sub", "mul"):
        return 0.0
    fa, fb = (formats[j] for j in node.args)
    if node.op != "mul":
        return NOISE_LSBS * max(fa.lsb, fb.lsb)
    peak_a, peak_b = (max(abs(v) for v in ranges.get(j, (f.min_value, f.max_value)))
                      for j, f in zip(node.args, (fa, fb), strict=True))
    return NOISE_LSBS * (peak_a * fb.lsb + peak_b * fa.lsb)


def assign_formats(dag: Dag, ranges: Mapping[int, tuple[float, float]], *, width: int = 18,
                   input_width: int | None = None, output_width: int | None = None, const_width: int = 18,
                   frac: int | None = None, margin_bits: int = 1,
                   overrides: Mapping[str | int, FixedFormat | int] | None = None,
                   max_width: int = 48, exact_products: bool = False) -> dict[int, FixedFormat]:
    """A fixed-point format for every node (see the module docstring for the rules).

    :param exact_products: multiplier outputs that feed no multiplier keep the full product (width wa + wb ≤ 2·width,
        frac fa + fb): no rounding
        or saturation right after a DSP block (shorter pipeline stages), the narrowing happens at the next op.
    :raises ValueError: a missing range, an unknown override key, a format wider than ``max_width``.
    """
    for name, w in (("width", width), ("const_width", const_width), ("max_width", max_width),
                    ("input_width", 2 if input_width is None else input_width),
                    ("output_width", 2 if output_width is None else output_width)):
        if not (isinstance(w, int) and w >= 2):
            raise ValueError(f"{name} must be an int ≥ 2, got {w!r}")
    labels = {node_label(dag, i): i for i in range(len(dag.nodes))}
    by_id: dict[int, FixedFormat | int] = {}
    for key, value in (overrides or {}).items():
        if isinstance(key, int) and 0 <= key < len(dag.nodes):
            by_id[key] = value
        elif key in labels:
            by_id[labels[key]] = value
        else:
            raise ValueError(f"override {key!r} names no signal of graph {dag.name!r}; signals: "
                             f"{', '.join(list(labels)[:40])}{' ...' if len(labels) > 40 else ''}")
    # the argument of a clamp must reach the clamp's bounds, so that the clamp (not the format) limits the value
    ranges = dict(ranges)
    for node in dag.nodes:
        if node.op == "clamp" and node.args[0] in ranges:
            lo, hi = ranges[node.args[0]]
            ranges[node.args[0]] = (min(lo, node.param[0]), max(hi, node.param[1]))
    # a state and its next value (and every state loading the same node) share one format: one range for all
    groups: dict[int, list[int]] = {}  # next value → it and the states loading it
    for s, x in dag.state_next.items():
        groups.setdefault(x, [x]).append(s)
    tied: dict[int, list[int]] = {}  # node → the nodes whose format it shares (itself included)
    for group in groups.values():
        known = [ranges[j] for j in group if j in ranges]
        inits = [dag.nodes[j].param for j in group if dag.nodes[j].op == "state"]
        if known:
            span = (min(min(r[0] for r in known), *inits), max(max(r[1] for r in known), *inits))
            for j in group:
                ranges[j] = span
        for j in group:
            tied[j] = group
    feeds_mul = {j for n in dag.nodes if n.op == "mul" for j in n.args}
    formats: dict[int, FixedFormat] = {}
    for i, node in enumerate(dag.nodes):
        label = node_label(dag, i)
        leader = next((j for j in tied.get(i, ()) if j in formats), None)
        if leader is not None:  # a state or next value whose partner already has its format
            if i in by_id and by_id[i] != formats[leader]:
                raise ValueError(f"override of {label!r}: a state and its next value share one format, set by "
                                 f"{node_label(dag, leader)!r} (built first, {formats[leader]}); override that one")
            formats[i] = formats[leader]
            continue
        nxt = dag.nodes[dag.state_next[i]] if node.op == "state" else None
        if node.op == "const":
            f = const_format(node.param, const_width)
        elif nxt is not None and nxt.op == "const" and i not in by_id and all(
                not const_format(nxt.param, const_width).quantise(dag.nodes[j].param)[1]
                for j in tied[i] if dag.nodes[j].op == "state"):
            f = const_format(nxt.param, const_width)  # loads a constant (a flag): the constant's format, if it fits
        elif node.op == "delay":
            f = formats[node.args[0]]
        elif node.op == "sign" and i not in by_id:
            f = FixedFormat(2, 0)
        elif (node.op == "mul" and exact_products and i not in by_id and i not in feeds_mul
              and sum(formats[j].width for j in node.args) <= 2 * width):
            fa, fb = (formats[j] for j in node.args)
            f = FixedFormat(fa.width + fb.width, fa.frac + fb.frac)
        else:
            if i not in ranges:
                raise ValueError(f"no range for signal {label!r}")
            lo, hi = ranges[i]
            margin = margin_bits
            noise = rounding_noise(dag, i, formats, ranges) if frac is None else 0.0
            if max(abs(lo), abs(hi)) < noise:
                lo, hi = min(lo, -noise), max(hi, noise)
            if node.op == "clamp":
                arg = formats[node.args[0]]
                lo = max(node.param[0], arg.min_value)
                hi = min(node.param[1], arg.max_value)
                margin = 0
            elif node.op in TABLE_BOUNDS:
                (lo, hi), margin = TABLE_BOUNDS[node.op], 0
            elif node.op == "output":
                arg_node = dag.nodes[node.args[0]]
                if arg_node.op == "clamp":
                    lo, hi = arg_node.param
                    margin = 0
            w = (input_width if node.op == "input" else output_width if node.op == "output" else None) or width
            override = by_id.get(i)
            if isinstance(override, FixedFormat):
                f = override
            elif isinstance(override, str) and override.split(":")[0] == "exact":
                f = _exact_format(dag, i, formats, _max_frac(override, label))
            elif frac is not None and override is None:
                f = format_for_range(lo, hi, frac, margin)
            else:
                f = width_format(lo, hi, int(override) if override is not None else w, margin)
        if (node.op in ("clamp", "relu", "cast", "output", "neg", "select")
                and not isinstance(by_id.get(i), FixedFormat)):
            arg_frac = max(formats[j].frac for j in (node.args[1:] if node.op == "select" else node.args))
            if f.frac > arg_frac:  # no more fraction bits than the arguments have: they would only be zeros
                f = FixedFormat(f.width, arg_frac)
        if f.width > max_width:
            raise ValueError(f"signal {label!r} ({node.op}) needs {f.width} bits ({f}), more than max_width "
                             f"= {max_width}: its range is {ranges.get(i)}; allow more bits or lower the precision")
        formats[i] = f
    return formats


def _max_frac(override: str, label: str) -> int | None:
    """F of an ``"exact:F"`` override (None for plain ``"exact"``)."""
    if override == "exact":
        return None
    _, _, value = override.partition(":")
    try:
        return int(value)
    except ValueError:
        raise ValueError(f"override {override!r} of {label!r}: expected 'exact' or 'exact:F' with F an int "
                         "(at most F fraction bits)") from None


def _exact_format(dag: Dag, i: int, formats: Mapping[int, FixedFormat], max_frac: int | None = None) -> FixedFormat:
    """The format that holds node ``i``'s value for any operands in theirs; with ``max_frac``, the fraction bits
    beyond F dropped (rounded by the design's rounding: with "truncate", dropping bits is a wire)."""
    f = _exact_full(dag, i, formats)
    if max_frac is not None and f.frac > max_frac:
        f = FixedFormat(f.width - (f.frac - max_frac), max_frac)
    return f


def _exact_full(dag: Dag, i: int, formats: Mapping[int, FixedFormat]) -> FixedFormat:
    node = dag.nodes[i]
    a = [formats[j] for j in node.args]
    if node.op in ("add", "sub"):
        frac = max(x.frac for x in a)
        return FixedFormat(max(x.width + frac - x.frac for x in a) + 1, frac)
    if node.op == "neg":
        return FixedFormat(a[0].width + 1, a[0].frac)
    if node.op in ("cast", "output", "relu", "clamp"):  # a clamp's bounds lie inside its argument's format
        return a[0]
    if node.op == "sign":
        return FixedFormat(2, 0)
    if node.op == "select":
        frac = max(x.frac for x in a[1:])
        return FixedFormat(max(x.width + frac - x.frac for x in a[1:]), frac)
    if node.op == "mul":
        for k, c in enumerate(node.args):  # by a power of two 2^p (integer 1 in its format): a shift, no growth
            if dag.nodes[c].op == "const" and formats[c].quantise(dag.nodes[c].param)[0] == 1:
                x = a[1 - k]
                return FixedFormat(x.width, x.frac + formats[c].frac)
        return FixedFormat(a[0].width + a[1].width, a[0].frac + a[1].frac)
    raise ValueError(f"override 'exact' is not defined for {node_label(dag, i)!r} (op {node.op})")


def log_closed_loop(dag: Dag, robot: str = "puma560", scenario: str = "nominal", seconds: float = 3.0,
                    joints: int | None = None, seed: int = 0, backend: str = "analytic",
                    model_source: str = "seed") -> dict[str, np.ndarray]:
    """Input samples of ``dag`` logged while its float evaluation controls ``robot`` in ``scenario``.

    One sample per 1 ms control period on the plant ``backend`` / ``model_source``
    (:class:`armbench.hdl.sim.plant.PlantLoop`).
    """
    from .golden import FloatStepper
    from .sim.plant import run_loop

    n = joints if joints is not None else len(dag.outputs)
    stepper = FloatStepper(dag)
    _, log = run_loop(stepper.step, dag.inputs, robot=robot, scenario=scenario, seconds=seconds, joints=n,
                      seed=seed, backend=backend, model_source=model_source)
    return {k: np.asarray(v) for k, v in log.items()}


__all__ = ["NOISE_LSBS", "RANGE_FLOOR", "assign_formats", "const_format", "log_closed_loop", "node_ranges",
           "rounding_noise", "width_format"]
