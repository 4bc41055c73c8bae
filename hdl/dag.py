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
| ``fuzzy_n``, ``fuzzy_z``, ``fuzzy_p`` | the normalised Gaussian membership of a in the set N, Z or P | — |
| | (:func:`armbench.baselines.fuzzy_hybrid.memberships`; a in units of the sets' spacing) | |
| ``cast`` | a (identity: where the fixed-point back end may narrow a signal to its own format) | — |
| ``delay`` | a at the previous sample (0 before the first) | — |
| ``state`` | a register with feedback: its next value x at the previous sample (``init`` before the first) | init |
| ``select`` | a where c ≥ 0, else b (args c, a, b) | — |
| ``sign`` | −1, 0 or +1: the sign of a (numpy's ``sign``; an integer-valued signal) | — |
| ``output`` | a, exported under a name | its name |

Evaluation is vectorised over samples: every input is an array of shape (T,) (or a scalar), samples in time
order (``delay`` and ``state`` shift by one sample along that axis). Every argument is built before the node
that uses it. The one exception is a ``state``'s next value: ``s = dag.state(init)`` makes the register (no
args), ``dag.set_next(s, x)`` (exactly once) names the node x it loads at the end of each sample, and x may be
built after s, through s itself (an accumulator ``set_next(s, dag.add(s, dx))``). That link is the only cycle a
graph may have, and it goes through the register (:attr:`Dag.state_next`). ``delay(a)`` is the special case of a
state with init 0 and next a, built after a.
"""

from __future__ import annotations

import dataclasses
import functools
from collections import Counter
from collections.abc import Mapping
from typing import Any

import numpy as np
from armbench.baselines.fuzzy_hybrid import LABELS, membership

#: the functions of one argument that the fixed-point back end builds as ROMs (:mod:`armbench.hdl.golden`), and
#: the interval each one's values lie in
TABLE_FUNCTIONS = {"sin": np.sin, "cos": np.cos, "tanh": np.tanh,
                   **{f"fuzzy_{label.lower()}": functools.partial(membership, index=k)
                      for k, label in enumerate(LABELS)}}
TABLE_BOUNDS = {"sin": (-1.0, 1.0), "cos": (-1.0, 1.0), "tanh": (-1.0, 1.0),
                **{f"fuzzy_{label.lower()}": (0.0, 1.0) for label in LABELS}}
UNARY = ("neg", *TABLE_FUNCTIONS, "relu", "delay", "clamp", "cast", "sign", "output")
BINARY = ("add", "sub", "mul")
TERNARY = ("select",)
OPS = ("input", "const", "state", *BINARY, *UNARY, *TERNARY)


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
        self._next: dict[int, int] = {}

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

    def table(self, function: str, a: int) -> int:
        """``function`` of ``a``, one of :data:`TABLE_FUNCTIONS` (a ROM in hardware)."""
        if function not in TABLE_FUNCTIONS:
            raise ValueError(f"unknown table function {function!r}; accepted: {', '.join(TABLE_FUNCTIONS)}")
        return self._add(function, (a,))

    def cast(self, a: int) -> int:
        """``a`` unchanged in float; the fixed-point back end gives it its own (usually narrower) format."""
        return self._add("cast", (a,))

    def delay(self, a: int) -> int:
        """``a`` one sample earlier (0 at the first sample)."""
        return self._add("delay", (a,))

    def state(self, init: float = 0.0) -> int:
        """A register with feedback, ``init`` at the first sample; its next value is named by :meth:`set_next`."""
        init = float(init)
        if not np.isfinite(init):
            raise ValueError(f"state init must be finite, got {init!r}")
        return self._add("state", (), init)

    def set_next(self, state: int, x: int) -> int:
        """Make node ``x`` the value state ``state`` takes at the next sample (once per state); returns ``state``.

        :raises ValueError: ``state`` is not a state node, already has a next value, or ``x`` is not a node (or is
            an output)."""
        if not (isinstance(state, int) and 0 <= state < len(self.nodes) and self.nodes[state].op == "state"):
            raise ValueError(f"set_next: {state!r} is not a state node of graph {self.name!r} (make one with "
                             "dag.state(init))")
        if state in self._next:
            raise ValueError(f"set_next: state {node_label(self, state)} already has its next value "
                             f"(node {self._next[state]}); each state is set exactly once")
        if not (isinstance(x, int) and 0 <= x < len(self.nodes)):
            raise ValueError(f"set_next: {x!r} is not a node id of this graph (0..{len(self.nodes) - 1})")
        if self.nodes[x].op == "output":
            raise ValueError(f"set_next: node {x} is an output; use the node it exports")
        self._next[state] = x
        return state

    def select(self, c: int, a: int, b: int) -> int:
        """``a`` where ``c`` ≥ 0, else ``b`` (in hardware: a mux on c's sign bit)."""
        return self._add("select", (c, a, b))

    def sign(self, a: int) -> int:
        """−1, 0 or +1 as ``a`` is negative, zero or positive."""
        return self._add("sign", (a,))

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

    @property
    def state_next(self) -> dict[int, int]:
        """State node id → the node it loads at the end of each sample (its next value), in build order."""
        return dict(self._next)

    def loads(self, register: int) -> int:
        """The node a register loads at the end of each sample: a state's next value, a delay's argument."""
        node = self.nodes[register]
        if node.op == "state":
            return self._next[register]
        if node.op == "delay":
            return node.args[0]
        raise ValueError(f"loads: node {node_label(self, register)} is a {node.op}, not a state or delay")

    def check_states(self) -> None:
        """``ValueError`` naming every state whose next value was never set (:meth:`set_next`)."""
        unset = [node_label(self, i) for i, n in enumerate(self.nodes) if n.op == "state" and i not in self._next]
        if unset:
            raise ValueError(f"graph {self.name!r}: state(s) {', '.join(unset)} have no next value; call "
                             "dag.set_next(state, x) once for each")

    def state_partition(self) -> tuple[list[int], list[int], list[int]]:
        """Node ids (each list in build order) split for evaluation with feedback: (nodes that depend on no state,
        the feedback core: states and nodes that depend on a state and feed some state's next value, the rest).

        The first and last groups can be evaluated over all samples at once; the core only sample by sample."""
        self.check_states()
        n = len(self.nodes)
        after = [False] * n  # depends on a state (or is one)
        for i, node in enumerate(self.nodes):
            after[i] = node.op == "state" or any(after[j] for j in node.args)
        feeds = [False] * n  # some state's next value depends on it
        for x in self._next.values():
            feeds[x] = True
        changed = True
        while changed:  # through the next links: a state feeds what its next feeds
            changed = False
            for i in range(n - 1, -1, -1):
                if feeds[i]:
                    for j in (*self.nodes[i].args, *((self._next[i],) if i in self._next else ())):
                        if not feeds[j]:
                            feeds[j] = changed = True
        core = [i for i in range(n) if after[i] and feeds[i]]
        return ([i for i in range(n) if not after[i]], core, [i for i in range(n) if after[i] and not feeds[i]])

    def live_nodes(self) -> set[int]:
        """Node ids that an output or a register (delay, state) needs: the registers and outputs themselves and
        every node they read, through a state's next value too. The other nodes reach nothing observable, and the
        generated hardware does not compute them."""
        live: set[int] = set()
        stack = [i for i, n in enumerate(self.nodes) if n.op in ("output", "delay", "state")]
        while stack:
            i = stack.pop()
            if i not in live:
                live.add(i)
                stack.extend(self.nodes[i].args)
                if i in self._next:
                    stack.append(self._next[i])
        return live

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
        values: dict[int, np.ndarray] = {}
        before, core, rest = self.state_partition()
        for i in before:
            values[i] = self._evaluate_node(i, values, arrays, length)
        if core:  # the feedback loop, one sample at a time
            samples: dict[int, list[float]] = {i: [] for i in core}
            current: dict[int, np.ndarray] = {}
            for k in range(length):
                for i in core:
                    node = self.nodes[i]
                    if node.op in ("state", "delay"):  # the previous sample of the next value / argument
                        x = self.loads(i)
                        first = node.param if node.op == "state" else 0.0
                        prev = first if k == 0 else (samples[x][k - 1] if x in samples else values[x][k - 1])
                        v = np.array([prev])
                    else:
                        step = {j: current[j] if j in current else values[j][k:k + 1] for j in node.args}
                        v = self._evaluate_node(i, step, {}, 1)
                    current[i] = v
                    samples[i].append(float(v[0]))
            values.update({i: np.array(samples[i], dtype=np.float64) for i in core})
        for i in rest:
            node = self.nodes[i]
            if node.op == "state":
                values[i] = np.concatenate([[node.param], values[self._next[i]][:-1]])
            else:
                values[i] = self._evaluate_node(i, values, arrays, length)
        if all_nodes:
            return {str(i): values[i] for i in range(len(self.nodes))}
        return {name: values[i] for name, i in self._outputs.items()}

    def _evaluate_node(self, i: int, values: Mapping[int, np.ndarray], arrays: Mapping[str, np.ndarray],
                       length: int) -> np.ndarray:
        """Float value of node ``i`` (not a state) from its arguments' ``values``, over ``length`` samples."""
        node = self.nodes[i]
        a = [values[j] for j in node.args]
        if node.op == "input":
            return np.broadcast_to(arrays[node.param], (length,)).astype(np.float64)
        if node.op == "const":
            return np.full(length, node.param)
        if node.op == "add":
            return a[0] + a[1]
        if node.op == "sub":
            return a[0] - a[1]
        if node.op == "mul":
            return a[0] * a[1]
        if node.op == "neg":
            return -a[0]
        if node.op == "clamp":
            return np.clip(a[0], *node.param)
        if node.op in TABLE_FUNCTIONS:
            return TABLE_FUNCTIONS[node.op](a[0])
        if node.op == "relu":
            return np.maximum(a[0], 0.0)
        if node.op == "delay":
            return np.concatenate([[0.0], a[0][:-1]])
        if node.op == "select":
            return np.where(a[0] >= 0.0, a[1], a[2])
        if node.op == "sign":
            return np.sign(a[0])
        if node.op in ("output", "cast"):
            return a[0]
        raise AssertionError(node.op)  # pragma: no cover - _add only creates known ops


def node_label(dag: Dag, i: int) -> str:
    """The readable name of node ``i``: its label, input/output name, or ``n<i>_<op>``."""
    node = dag.nodes[i]
    if i in dag.labels:
        return dag.labels[i]
    if node.op in ("input", "output"):
        return str(node.param)
    return f"n{i}_{node.op}"


__all__ = ["BINARY", "OPS", "TABLE_BOUNDS", "TABLE_FUNCTIONS", "TERNARY", "UNARY", "Dag", "Node", "node_label"]
