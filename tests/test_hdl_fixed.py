"""Fixed-point formats of armbench.hdl.fixed: round trip, rounding modes, saturation counts, wide integers."""

import numpy as np
import pytest
from armbench.hdl.fixed import FixedFormat, clip_ints, format_for_range, rescale, shift_right


def test_properties_and_round_trip():
    f = FixedFormat(16, 8)
    assert (f.min_int, f.max_int, f.lsb) == (-32768, 32767, 1 / 256)
    x = np.arange(-32768, 32768) / 256.0
    ints, over = f.quantise(x)
    assert over == 0 and ints.dtype == np.int64
    np.testing.assert_array_equal(f.to_float(ints), x)
    u = FixedFormat(8, 0, signed=False)
    assert (u.min_int, u.max_int) == (0, 255)


def test_rounding_modes():
    f = FixedFormat(8, 1)  # lsb 0.5
    x = np.array([0.25, 0.24, -0.25, -0.26, 0.74, -0.75])
    near, _ = f.quantise(x, "nearest")
    trunc, _ = f.quantise(x, "truncate")
    np.testing.assert_array_equal(near, [1, 0, 0, -1, 1, -1])   # half up: 0.5 → 1, -0.5 → 0
    np.testing.assert_array_equal(trunc, [0, 0, -1, -1, 1, -2])  # floor
    # shift_right agrees with the float definitions
    i = np.arange(-1000, 1000)
    np.testing.assert_array_equal(shift_right(i, 3, "nearest"), np.floor(i / 8 + 0.5).astype(int))
    np.testing.assert_array_equal(shift_right(i, 3, "truncate"), np.floor(i / 8).astype(int))
    np.testing.assert_array_equal(shift_right(i, -2), i * 4)


def test_saturation_counts_and_extremes():
    f = FixedFormat(8, 4)  # [-8, 7.9375]
    ints, over = f.quantise([100.0, -100.0, 7.96, -8.0, 0.0, np.inf, -np.inf])
    np.testing.assert_array_equal(ints, [127, -128, 127, -128, 0, 127, -128])
    assert over == 4  # ±100 and ±inf; 7.96·16 = 127.36 rounds to 127 and -8 is -128: both fit
    _, over2 = f.quantise([7.97])  # 127.52 → 128 → saturates
    assert over2 == 1


def test_rescale():
    to = FixedFormat(8, 2)
    ints, over = rescale(np.array([1023, -1024, 5, 6, -6]), 4, to)  # >> 2 with round half up
    np.testing.assert_array_equal(ints, [127, -128, 1, 2, -1])
    assert over == 2
    ints, over = rescale(np.array([3]), 0, FixedFormat(8, 4))  # left shift
    assert ints[0] == 48 and over == 0
    with pytest.raises(ValueError, match="integers"):
        rescale(np.array([1.5]), 0, to)


def test_clip_ints_counts_and_keeps_the_integer_kind():
    """The one clip of the golden models (formats, clamps, ReLU, MLP saturation): int64 and Python ints alike."""
    got, over = clip_ints(np.array([-5, -1, 0, 3, 9]), -2, 4)
    assert got.tolist() == [-2, -1, 0, 3, 4] and over == 2 and got.dtype == np.int64
    wide = np.array([-(1 << 70), 0, 1 << 70], dtype=object)
    got, over = clip_ints(wide, 0, None)  # a ReLU: no upper bound
    assert got.tolist() == [0, 0, 1 << 70] and over == 1 and got.dtype == object
    got, over = clip_ints(wide, None, 1 << 65)
    assert got.tolist() == [-(1 << 70), 0, 1 << 65] and over == 1


def test_golden_relu_of_wide_integers():
    """A ReLU in the golden model on integers wider than int64 (Python ints) clips negatives to 0."""
    from armbench.hdl.dag import Dag
    from armbench.hdl.golden import QuantisedDag

    dag = Dag("wide_relu")
    dag.output("y", dag.relu(dag.input("x")))
    qdag = QuantisedDag(dag, {i: FixedFormat(70, 0) for i in range(len(dag.nodes))})
    res = qdag.evaluate_int({"x": np.array([-(1 << 68), -1, 0, 5, 1 << 68], dtype=object)})
    assert qdag.wide and res.values[dag.outputs["y"]].tolist() == [0, 0, 0, 5, 1 << 68]


def test_wide_integers_are_exact():
    f = FixedFormat(80, 70)
    ints, over = f.quantise([0.5, -1.0, 1e6])
    assert ints.dtype == object and over == 1
    assert ints[0] == 1 << 69 and ints[1] == -(1 << 70) and ints[2] == f.max_int
    back, _ = rescale(ints, 70, FixedFormat(16, 8))
    np.testing.assert_array_equal(back.astype(np.int64), [128, -256, 32767])
    big, _ = rescale(np.array([1 << 60], dtype=np.int64), 0, FixedFormat(100, 20))
    assert big[0] == (1 << 80)


def test_format_for_range():
    f = format_for_range(-3.0, 2.5, frac=8, margin_bits=0)
    assert f.frac == 8 and f.quantise([-3.0, 2.5])[1] == 0
    assert FixedFormat(f.width - 1, 8).quantise([-3.0, 2.5])[1] > 0  # narrowest
    g = format_for_range(-3.0, 2.5, frac=8, margin_bits=2)
    assert g.width == f.width + 2
    assert format_for_range(0.0, 0.0, frac=4).width >= 2


@pytest.mark.parametrize("kwargs", [dict(width=1, frac=0), dict(width=8.0, frac=0), dict(width=8, frac=1.5)])
def test_bad_formats(kwargs):
    with pytest.raises(ValueError):
        FixedFormat(**kwargs)


def test_bad_inputs():
    with pytest.raises(ValueError, match="NaN"):
        FixedFormat(8, 0).quantise([np.nan])
    with pytest.raises(ValueError, match="rounding"):
        FixedFormat(8, 0).quantise([1.0], rounding="even")
    with pytest.raises(ValueError, match="range"):
        format_for_range(1.0, -1.0, 4)


def test_a_tool_that_overruns_its_timeout_is_a_clear_error(tmp_path):
    """A synthesis tool that does not finish raises RuntimeError naming it and its log (which holds the output
    so far), not subprocess's TimeoutExpired."""
    import sys

    from armbench.hdl.synth import _run

    log = tmp_path / "tool.log"
    cmd = [sys.executable, "-c", "import time; print('placing', flush=True); time.sleep(30)"]
    with pytest.raises(RuntimeError, match="did not finish within 1 s"):
        _run(cmd, log, tmp_path, timeout=1.0)
    assert "placing" in log.read_text()
    assert "ok" in _run([sys.executable, "-c", "print('ok')"], log, tmp_path, timeout=30.0)


@pytest.mark.parametrize("option, value", [("router", "router3"), ("placer", "annealing")])
def test_an_unknown_nextpnr_router_or_placer_is_refused_before_any_tool_runs(tmp_path, option, value):
    from armbench.hdl.synth import synthesise

    with pytest.raises(ValueError, match=f"{option} must be one of .* got '{value}'"):
        synthesise([tmp_path / "missing.vhd"], "top", tmp_path / "out", **{option: value})
    assert not (tmp_path / "out").exists()


def test_width_format_of_a_signal_that_never_left_zero():
    """A range of exactly [0, 0] (a signal that stayed 0 on the log) gets the documented floor magnitude, in the
    asked width, instead of climbing fraction bits forever."""
    from armbench.hdl.ranges import RANGE_FLOOR, width_format

    f = width_format(0.0, 0.0, 18, 1)
    assert f.width == 18 and f.max_value >= RANGE_FLOOR and f.max_value < 8 * RANGE_FLOOR
    assert width_format(-RANGE_FLOOR, RANGE_FLOOR, 18, 1) == f


def test_a_difference_of_nearly_equal_terms_holds_its_operands_rounding():
    """3.1·x − (1.3·x + 1.8·x): the float difference is round-off (~1e-15 of the terms), far below their 18-bit
    rounding, which differs between the two sides. Its format holds NOISE_LSBS of the operands' LSBs
    (rounding_noise), so the golden model does not saturate there, and the difference stays within those LSBs of
    the float one; a format fitted to the float values alone saturates on a third of the samples."""
    from armbench.hdl.dag import Dag
    from armbench.hdl.golden import QuantisedDag
    from armbench.hdl.ranges import NOISE_LSBS, assign_formats, node_ranges

    dag = Dag("cancel")
    x = dag.input("x")
    p, q = dag.mul(x, dag.const(3.1)), dag.add(dag.mul(x, dag.const(1.3)), dag.mul(x, dag.const(1.8)))
    d = dag.sub(p, q)
    dag.output("d", d)
    xs = {"x": np.random.default_rng(0).uniform(-40.0, 40.0, 500)}
    ranges = node_ranges(dag, xs)
    assert max(abs(v) for v in ranges[d]) < 1e-9
    formats = assign_formats(dag, ranges, width=18, input_width=18)
    lsb = max(formats[p].lsb, formats[q].lsb)
    assert formats[d].max_value >= 2 * lsb and NOISE_LSBS >= 2
    out, res = QuantisedDag(dag, formats).evaluate(xs)
    assert res.overflows[d] == 0 and 0 < np.max(np.abs(out["d"])) <= NOISE_LSBS * lsb
    narrow = dict(formats)
    narrow[d] = FixedFormat(18, 17 - int(np.floor(np.log2(max(abs(v) for v in ranges[d])))) - 2)
    narrow[dag.outputs["d"]] = narrow[d]
    assert QuantisedDag(dag, narrow).evaluate(xs)[1].overflows[d] > 100
