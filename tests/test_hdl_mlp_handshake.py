"""The MLP policy design's status interface (the one every generated controller has): ``overflow`` and its counter
against the golden model's per-sample saturations, too-early starts (ignored and counted in ``missed_count``) and a
synchronous reset in the middle of a sample, in GHDL (one cocotb run, all checks), and a deliberately broken copy
per check that must fail."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from armbench.hdl import mlp
from armbench.hdl.fixed import FixedFormat
from armbench.hdl.frontends.policy import Layer, MlpSpec
from armbench.hdl.sim.runner import GHDL_MISSING, ghdl_available
from armbench.hdl.vhdl import COUNTER_BITS

needs_ghdl = pytest.mark.skipif(not ghdl_available(), reason=GHDL_MISSING)
# 10-bit formats and a 256-entry table keep the design small; the hidden ReLU layer's format holds only [0, 2), so
# full-range vectors saturate it at its top (an overflow) on some samples and at its zero (the law) on most
QUANTISE = dict(in_width=10, weight_width=10, act_width=10, table_bits=8, table_width=10, margin_bits=0,
                overrides={"dense0.out": FixedFormat(10, 8)})


def small_spec() -> MlpSpec:
    """A PPO-like net: VecNormalize (clip ±3), 3 → 4 ReLU → 3 tanh → 2, output clipped to [-1, 1]."""
    rng = np.random.default_rng(0)
    layers = [Layer(rng.normal(0, 0.8, (4, 3)), rng.normal(0, 0.2, 4), "relu"),
              Layer(rng.normal(0, 2.0, (3, 4)), rng.normal(0, 0.2, 3), "tanh"),
              Layer(rng.normal(0, 1.0, (2, 3)), rng.normal(0, 0.1, 2), "identity")]
    return MlpSpec(layers, np.array([0.5, -1.0, 2.0]), np.array([1.0, 2.0, 0.5]), 3.0, "clip", np.full(2, -1.0),
                   np.full(2, 1.0), "PPO")


@pytest.fixture(scope="module")
def net():
    """The quantised net and its vectors: corner cases, full-range draws and quantised observations."""
    spec = small_spec()
    obs = np.random.default_rng(1).normal(spec.obs_mean, spec.obs_std, (500, spec.n_obs))
    q = mlp.quantise_mlp(spec, obs, **QUANTISE)
    vectors = mlp.bit_exact_vectors(q, 24, obs[:12], seed=2)
    return q, vectors


# -- golden model ---------------------------------------------------------------------------------------------------
def test_overflow_per_sample_is_the_saturations_beyond_the_law(net):
    """The flag is set exactly at the samples where some stage's re-aligned value passes a bound that is not the
    law's (recomputed here in float from the formats): the ReLU's top, not its zero, the VecNormalize clip, the
    tanh table's address range or the PPO clip, all of which these vectors also hit."""
    q, vectors = net
    assert [la.law_bounds for la in q.layers] == [(True, True), (True, False), (True, True), (True, True)]
    out, trace = mlp.golden_mlp(q, vectors, trace=True)
    np.testing.assert_array_equal(mlp.golden_mlp(q, vectors), out)  # the plain call is unchanged
    x = q.in_fmt.to_float(vectors)
    want = np.zeros(len(vectors), dtype=bool)
    law_hits = []
    for layer, got in zip(q.layers, trace["outputs"], strict=True):
        acc = x @ layer.w_fmt.to_float(layer.dense_weight()).T + np.ldexp(layer.bias.astype(np.float64),
                                                                           -layer.acc_frac)
        y = np.floor(np.ldexp(acc, layer.out_fmt.frac) + 0.5)
        lo, hi = y < layer.lo, y > layer.hi
        want |= np.any(lo & (not layer.law_bounds[0]) | hi & (not layer.law_bounds[1]), axis=1)
        law_hits.append(bool(np.any(lo | hi)))
        x = layer.result_fmt.to_float(got)
    np.testing.assert_array_equal(trace["overflow_per_sample"], want)
    assert want.any() and not want.all() and all(law_hits)
    assert trace["overflows"][1] > 0 and trace["overflows"][0] == trace["overflows"][2] == trace["overflows"][3] == 0
    # a clip that does not fit its format saturates at the format's limit: that is an overflow
    narrow = mlp.quantise_mlp(q.spec, q.spec.obs_mean[None, :], **{**QUANTISE, "overrides": {
        "norm.out": FixedFormat(10, 8)}})
    assert narrow.layers[0].law_bounds == (False, False) and narrow.layers[0].hi == FixedFormat(10, 8).max_int


def test_ports_and_header(net, tmp_path):
    """The status ports with the graph designs' declarations, the start spacing and reset in the header; a net that
    cannot overflow drives overflow with '0' and has no overflow counter logic."""
    q, _ = net
    em = mlp.emit_mlp_vhdl(q, reuse=4, out_dir=tmp_path)
    text = em.path.read_text()
    assert "    overflow : out std_logic;" in text
    for port in ("overflow_count", "missed_count"):
        assert f"    {port} : out unsigned({COUNTER_BITS - 1} downto 0);" in text
    assert f"a start fewer than {em.latency + 1} cycles after the last accepted one" in text
    assert "overflow at hi" in text and "overflow_cnt + 1" in text
    # as if the ReLU's top were a law's bound too
    safe = dataclasses.replace(q, layers=[dataclasses.replace(la, law_bounds=(True, True)) for la in q.layers])
    text = mlp.emit_mlp_vhdl(safe, reuse=4, out_dir=tmp_path / "safe").path.read_text()
    assert "overflow_r <= '0';" in text and "overflow_cnt + 1" not in text and "_sat" not in text


def test_offsets_must_be_inside_the_sample(net, tmp_path):
    q, vectors = net
    em = mlp.emit_mlp_vhdl(q, reuse=4, out_dir=tmp_path)
    for bad in ({"early": {1: [em.latency + 1]}}, {"early": {1: [2, 2]}}, {"reset_at": {1: 0}},
                {"reset_at": {len(vectors): 3}}):
        with pytest.raises(ValueError, match=r"offsets must be distinct and in 1\.\."):
            mlp.simulate_mlp_handshake(q, em, vectors, tmp_path / "sim", **bad)


# -- GHDL -----------------------------------------------------------------------------------------------------------
def handshake_run(q, em, vectors, tmp_path, name: str, text: str | None = None) -> mlp.MlpRun:
    """One cocotb run of ``em`` (or the VHDL ``text`` in its place): too-early starts one cycle after a start, in
    the middle and at the edge where done rises, and two resets interrupting a sample, at the done edge before
    sample 11 and in the middle of the sample before 14."""
    latency = em.latency
    if text is not None:
        path = tmp_path / name / f"{em.entity}.vhd"
        path.parent.mkdir(parents=True)
        path.write_text(text)
        em = dataclasses.replace(em, path=path)
    early = {2: [1, latency], 5: [latency // 2], 9: [1, 2, latency]}
    return mlp.simulate_mlp_handshake(q, em, vectors, tmp_path / f"sim_{name}", early=early,
                                      reset_at={11: latency, 14: latency // 2})


@pytest.fixture(scope="module")
def design(net, tmp_path_factory):
    q, _ = net
    return mlp.emit_mlp_vhdl(q, reuse=4, out_dir=tmp_path_factory.mktemp("mlp_hs"))


@needs_ghdl
def test_ghdl_mlp_overflow_early_starts_and_reset(net, design, tmp_path):
    """Outputs, the overflow flag and both counters after every sample equal the golden model's, with too-early
    starts ignored and counted and two mid-sample resets (checked inside the testbench: everything 0 right after
    the reset edge, no done for the dropped sample, done exactly at the latency otherwise)."""
    q, vectors = net
    run = handshake_run(q, design, vectors, tmp_path, "ok")
    assert run.sim.passed, run.sim.log[-3000:]
    assert run.outputs_differing == 0 and run.overflow_differing == 0 and run.counts_differing == 0
    assert run.expected_overflow.any() and not run.expected_overflow.all()
    assert run.got_counts[10, 1] == 6 and run.got_counts[-1, 1] == 0  # early starts counted; reset clears it


BROKEN = {  # what each copy breaks, the VHDL it replaces and with what
    "relu_zero_counted": ("l1_sat <= '1' when l1_hi /= (l1_hi'range => '0') else '0';",
                          "l1_sat <= '1' when l1_hi /= (l1_hi'range => '0') or l1_lo /= (l1_lo'range => '0') "
                          "else '0';"),
    "every_start_accepted": ("  accept <= start and not busy;", "  accept <= start;"),
    "stale_output_after_reset": ("        l3_y <= (others => (others => '0'));\n", ""),
}


@needs_ghdl
@pytest.mark.parametrize("broken", list(BROKEN))
def test_ghdl_mlp_broken_copy_fails(net, design, tmp_path, broken):
    """Each check above fails on a copy broken for it: a ReLU's zero counted as an overflow (flags and counter
    differ, outputs do not), every start accepted (the sample in flight restarts on other inputs), the outputs not
    cleared by rst (a stale result right after a reset)."""
    q, vectors = net
    old, new = BROKEN[broken]
    text = design.path.read_text()
    assert text.count(old) == 1
    run = handshake_run(q, design, vectors, tmp_path, broken, text.replace(old, new))
    if broken == "relu_zero_counted":
        assert run.sim.passed and run.outputs_differing == 0
        assert run.overflow_differing > 0 and run.counts_differing > 0
    elif broken == "every_start_accepted":
        assert not run.sim.passed and "done" in run.sim.log
    else:
        assert not run.sim.passed and "not at reset values right after a reset" in run.sim.log
