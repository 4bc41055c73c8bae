"""Products by constant gains as shift-add trees (no multiplier), shared by the smc-cf and pd front ends.

A gain is rounded to a few signed powers of two (:func:`signed_digits`); Σ gain·x is then a balanced tree of adds
and subtracts of shifted copies of x (:func:`shift_add`; a product by a power of two is a wire in hardware). Such a
graph is exact up to the law's clamps with :func:`shift_add_overrides`. The terms are labelled ``<sum>_t<k>``
(:func:`is_shift_add` recognises a graph by them) and the inner adds ``<sum>_a<k>``.
"""

from __future__ import annotations

import heapq
import math
import re
from collections.abc import Callable, Sequence

import numpy as np
from armbench.hdl.dag import Dag

TERM_SUFFIX = "_t"  # a shifted term of a shift-add sum is labelled <sum>_t<k>


def signed_digits(value: float, digits: int) -> list[tuple[int, int]]:
    """``value`` ≈ Σ sign·2^exponent with at most ``digits`` terms, as [(sign ±1, exponent)], largest first.

    Greedy: each term is the signed power of two nearest to what is left (the canonical-signed-digit form
    truncated to its leading digits, with rounding); stops early when the value is represented exactly
    (to 2^-40 relative)."""
    if not (isinstance(digits, int) and digits >= 1):
        raise ValueError(f"gain digits must be an int ≥ 1, got {digits!r}")
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"a gain rounded to signed digits must be finite and > 0, got {value!r}")
    terms: list[tuple[int, int]] = []
    rest = float(value)
    for _ in range(digits):
        if abs(rest) <= abs(value) * 2.0**-40:  # exact up to float rounding of the folded gain
            break
        lo = math.floor(math.log2(abs(rest)))
        exp = lo if abs(abs(rest) - 2.0**lo) <= abs(2.0 ** (lo + 1) - abs(rest)) else lo + 1
        sign = 1 if rest > 0 else -1
        terms.append((sign, exp))
        rest -= sign * 2.0**exp
    return terms


def join_lowest(items: Sequence[tuple[int, int, int]], combine: Callable[[int, int, int, int], tuple[int, int]],
                on_join: Callable[[int, bool, int], int] | None = None) -> tuple[int, int, int]:
    """Join (level, sign, node) items two lowest levels first (a Huffman code on arrival levels, so a late operand
    passes through few operations) with ``combine(a, sign_a, b, sign_b) -> (node, sign)``; a joined node's level is
    one more than its operands' larger. ``on_join(node, is_root, count)`` may replace (label) each joined node.
    Returns the root's (level, sign, node)."""
    heap = [(level, k, sign, node) for k, (level, sign, node) in enumerate(items)]
    heapq.heapify(heap)
    count = len(heap)
    while len(heap) > 1:
        la, _, sa, a = heapq.heappop(heap)
        lb, _, sb, b = heapq.heappop(heap)
        node, sign = combine(a, sa, b, sb)
        if on_join is not None:
            node = on_join(node, not heap, count)
        heapq.heappush(heap, (max(la, lb) + 1, count, sign, node))
        count += 1
    level, _, sign, node = heap[0]
    return level, sign, node


def signed_sum(dag: Dag) -> Callable[[int, int, int, int], tuple[int, int]]:
    """The :func:`join_lowest` combiner of sign·node terms into their sum: an add for equal signs, one subtraction
    (positive) for mixed signs, so the sum needs no negation of its own."""
    def combine(a: int, sa: int, b: int, sb: int) -> tuple[int, int]:
        if sa == sb:
            return dag.add(a, b), sa
        return (dag.sub(a, b), 1) if sa > 0 else (dag.sub(b, a), 1)

    return combine


def shift_add(dag: Dag, products: list[tuple[float, int, int]], digits: int, label: str) -> int:
    """Σ gain·x over ``products`` [(gain, node, level)] as a balanced tree of shifted copies of the nodes.

    Each gain becomes ≤ ``digits`` signed powers of two (a product by a power of two is a wire in hardware). The
    tree is built like a Huffman code on arrival levels (``level``: adders in series before the node), so a late
    operand (Δe) passes through as few adders as possible; a negative term is subtracted where it meets a positive
    one, and a sum of gains > 0 always has a positive root."""
    items: list[tuple[int, int, int]] = []  # (level, sign, node)
    for gain, node, level in products:
        if gain == 0.0:
            continue
        for sign, exp in signed_digits(gain, digits):
            term = dag.mul(node, dag.const(2.0**exp))
            items.append((level, sign, dag.set_label(term, f"{label}{TERM_SUFFIX}{len(items)}")))
    if not items:
        return dag.const(0.0)
    _, sign, root = join_lowest(items, signed_sum(dag), lambda node, is_root, count: dag.set_label(
        node, label if is_root else f"{label}_a{count}"))
    if sign < 0:  # pragma: no cover - only with a negative gain sum, which smc_cf_gains rules out
        raise AssertionError("negative shift-add root")
    return root


def shift_add_overrides(dag: Dag, exact: str, tree: str, output_width: int = 18, guard_bits: int = 3
                        ) -> dict[str, str]:
    """Overrides of a shift-add graph: labels matching ``exact`` are exact; labels matching ``tree`` (its group 1:
    the joint number j) hold their value for any inputs ("exact") with at most ``guard_bits`` more fraction bits
    than joint j's output (``output_width`` bits for the bounds of the clamp labelled ``tau_clamp{j}``).

    The shifted terms then drop their lower bits (a wire when the design truncates), so the adders stay narrow and
    the error stays below (terms)·2^−(F_out + guard); nothing saturates, the law's clamps are the only limits."""
    from armbench.hdl.ranges import width_format

    limits = {label[len("tau_clamp"):]: dag.nodes[i].param[1] for i, label in dag.labels.items()
              if re.fullmatch(r"tau_clamp\d+", label)}
    out: dict[str, str] = {}
    for label in dag.labels.values():
        if re.fullmatch(exact, label):
            out[label] = "exact"
            continue
        m = re.fullmatch(tree, label)
        if m:
            frac = width_format(-limits[m.group(1)], limits[m.group(1)], output_width, 0).frac + guard_bits
            out[label] = f"exact:{frac}"
    return out


def is_shift_add(dag: Dag) -> bool:
    """True when ``dag`` has shift-add sums (a product node labelled as a :func:`shift_add` term)."""
    return any(dag.nodes[i].op == "mul" and re.fullmatch(rf".+{TERM_SUFFIX}\d+", label)
               for i, label in dag.labels.items())


__all__ = ["TERM_SUFFIX", "is_shift_add", "shift_add", "shift_add_overrides", "signed_digits"]
