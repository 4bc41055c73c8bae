"""The float dataflow graph every HDL front end lowers to, and its reference (float64) evaluation.

A front end (a controller law, a policy) builds a :class:`Dag` of scalar operations; the fixed-point back end
assigns each node a format from range analysis, evaluates it bit-exactly in integers (the golden model) and
emits VHDL from it. The float evaluation here is the meaning of the graph: a front end is right when
``Dag.evaluate`` reproduces the float controller it lowers.

Nodes (``Node.op``; ``args`` are node ids, ``param`` an op's constant data):

| op | value | param |
|---|---|---|
| ``input`` | the named input sample | its name |
| ``const`` | a constant | the value (float) |
| ``add``, ``sub``, ``mul`` | a + b, a − b, a · b | — |
| ``neg`` | −a | — |
| ``clamp`` | min(max(a, lo), hi) | (lo, hi) |
| ``sin``, ``cos``, ``tanh``, ``relu`` | the function of a (rad for sin/cos) | — |
| ``cast`` | a (identity: where the fixed-point back end may narrow a signal to its own format) | — |
| ``delay`` | a at the previous sample (0 before the first) | — |
| ``output`` | a, exported under a name | its name |

Evaluation is vectorised over samples: every input is an array of shape (T,) (or a scalar), samples in time
order (``delay`` shifts by one sample along that axis). The graph is acyclic; ``delay`` only refers to nodes
built before it.
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from collections.abc import Mapping
from typing import Any

import numpy as np

UNARY = ("neg", "sin", "cos", "tanh", "relu", "delay", "clamp", "cast", "output")
BINARY = ("add", "sub", "mul")
OPS = ("input", "const", *BINARY, *UNARY)


@dataclasses.dataclass(frozen=True)
class Node:
    """One scalar operation: ``op`` applied to the nodes ``args`` (ids), with ``param`` (see module table)."""

    op: str
    args: tuple[int, ...] = ()
    param: Any = None


class Dag:
    """A scalar float dataflow graph built node by node (ids are indices in :attr:`nodes`, in build order)."""

    def __init__(self, name: str = "dag"):
        self.name = name
        self.nodes: list[Node] = []
        self._consts: dict[float, int] = {}
        self._inputs: dict[str, int] = {}
        self._outputs: dict[str, int] = {}
        #: optional readable names of nodes (id → name), used in reports and generated code; no effect on values
        self.labels: dict[int, str] = {}

    # -- building ----------------------------------------------------------------------------------------------
    def _add(self, op: str, args: tuple[int, ...] = (), param: Any = None) -> int:
        for a in args:
            if not (isinstance(a, int) and 0 <= a < len(self.nodes)):
                raise ValueError(f"{op}: argument {a!r} is not a node id of this graph (0..{len(self.nodes) - 1})")
            if self.nodes[a].op == "output":
                raise ValueError(f"{op}: node {a} is an output; use the node it exports")
        self.nodes.append(Node(op, tuple(args), param))
        return len(self.nodes) - 1

    def input(self, name: str) -> int:
        """A named input (one per name)."""
        if name in self._inputs:
            raise ValueError(f"input {name!r} is defined twice")
        self._inputs[name] = self._add("input", (), name)
        return self._inputs[name]

    def const(self, value: float) -> int:
        """A constant (shared between uses)."""
        value = float(value)
        if not np.isfinite(value):
            raise ValueError(f"constant must be finite, got {value!r}")
        if value not in self._consts:
            self._consts[value] = self._add("const", (), value)
        return self._consts[value]

    def add(self, a: int, b: int) -> int:
        return self._add("add", (a, b))

    def sub(self, a: int, b: int) -> int:
        return self._add("sub", (a, b))

    def mul(self, a: int, b: int) -> int:
        return self._add("mul", (a, b))

    def neg(self, a: int) -> int:
        return self._add("neg", (a,))

    def clamp(self, a: int, lo: float, hi: float) -> int:
        if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
            raise ValueError(f"clamp bounds must be finite with lo <= hi, got ({lo!r}, {hi!r})")
        return self._add("clamp", (a,), (float(lo), float(hi)))

    def sin(self, a: int) -> int:
        return self._add("sin", (a,))

    def cos(self, a: int) -> int:
        return self._add("cos", (a,))

    def tanh(self, a: int) -> int:
        return self._add("tanh", (a,))

    def relu(self, a: int) -> int:
        return self._add("relu", (a,))

    def cast(self, a: int) -> int:
        """``a`` unchanged in float; the fixed-point back end gives it its own (usually narrower) format."""
        return self._add("cast", (a,))

    def delay(self, a: int) -> int:
        """``a`` one sample earlier (0 at the first sample)."""
        return self._add("delay", (a,))

    def output(self, name: str, a: int) -> int:
        if name in self._outputs:
            raise ValueError(f"output {name!r} is defined twice")
        self._outputs[name] = self._add("output", (a,), name)
        return self._outputs[name]

    def set_label(self, node: int, label: str) -> int:
        """Give node ``node`` a readable name (reports, generated signal names); returns ``node``."""
        if not (isinstance(node, int) and 0 <= node < len(self.nodes)):
            raise ValueError(f"set_label: {node!r} is not a node id of this graph")
        if not (isinstance(label, str) and label.isidentifier()):
            raise ValueError(f"set_label: label must be an identifier, got {label!r}")
        self.labels[node] = label
        return node

    # -- reading -----------------------------------------------------------------------------------------------
    @property
    def inputs(self) -> dict[str, int]:
        """Input name → node id, in build order."""
        return dict(self._inputs)

    @property
    def outputs(self) -> dict[str, int]:
        """Output name → node id, in build order."""
        return dict(self._outputs)

    def op_counts(self) -> Counter:
        """How many nodes of each op."""
        return Counter(n.op for n in self.nodes)

    def evaluate(self, inputs: Mapping[str, Any], *, all_nodes: bool = False) -> dict[str, np.ndarray]:
        """Float64 value of every output (or, with ``all_nodes``, of every node id as ``str(id)``) for ``inputs``.

        :param inputs: input name → array (T,) of samples in time order, or a scalar; every input is required.
        """
        missing = [k for k in self._inputs if k not in inputs]
        unknown = [k for k in inputs if k not in self._inputs]
        if missing or unknown:
            raise ValueError(f"graph {self.name!r}: missing inputs {missing}, unknown inputs {unknown}; "
                             f"expected {list(self._inputs)}")
        arrays = {k: np.atleast_1d(np.asarray(v, dtype=np.float64)) for k, v in inputs.items()}
        length = max(a.shape[0] for a in arrays.values()) if arrays else 1
        values: list[np.ndarray] = []
        for node in self.nodes:
            a = [values[i] for i in node.args]
            if node.op == "input":
                v = np.broadcast_to(arrays[node.param], (length,)).astype(np.float64)
            elif node.op == "const":
                v = np.full(length, node.param)
            elif node.op == "add":
                v = a[0] + a[1]
            elif node.op == "sub":
                v = a[0] - a[1]
            elif node.op == "mul":
                v = a[0] * a[1]
            elif node.op == "neg":
                v = -a[0]
            elif node.op == "clamp":
                v = np.clip(a[0], *node.param)
            elif node.op == "sin":
                v = np.sin(a[0])
            elif node.op == "cos":
                v = np.cos(a[0])
            elif node.op == "tanh":
                v = np.tanh(a[0])
            elif node.op == "relu":
                v = np.maximum(a[0], 0.0)
            elif node.op == "delay":
                v = np.concatenate([[0.0], a[0][:-1]])
            elif node.op in ("output", "cast"):
                v = a[0]
            else:  # pragma: no cover - _add only creates known ops
                raise AssertionError(node.op)
            values.append(v)
        if all_nodes:
            return {str(i): v for i, v in enumerate(values)}
        return {name: values[i] for name, i in self._outputs.items()}


def node_label(dag: Dag, i: int) -> str:
    """The readable name of node ``i``: its label, input/output name, or ``n<i>_<op>``."""
    node = dag.nodes[i]
    if i in dag.labels:
        return dag.labels[i]
    if node.op in ("input", "output"):
        return str(node.param)
    return f"n{i}_{node.op}"


__all__ = ["BINARY", "OPS", "UNARY", "Dag", "Node", "node_label"]
