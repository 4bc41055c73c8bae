"""The GHDL build cache of armbench.hdl.sim.runner: one build per VHDL text, a new one when the text changes."""

import pytest
from armbench.hdl.sim.runner import build, ghdl_available, ghdl_backend

ENTITY = """library ieee;
use ieee.std_logic_1164.all;
entity inv is
  port (a : in std_logic; y : out std_logic);
end entity inv;
architecture rtl of inv is
begin
  y <= {expr};
end architecture rtl;
"""


@pytest.mark.skipif(not ghdl_available(), reason="ghdl is not on PATH (sudo apt-get install ghdl)")
def test_a_build_is_reused_for_the_same_text_only(tmp_path):
    src = tmp_path / "inv.vhd"
    src.write_text(ENTITY.format(expr="not a"))
    first, log = build([src], "inv", tmp_path / "cache")
    assert first is not None, log
    again, _ = build([src], "inv", tmp_path / "cache")
    assert again == first
    if ghdl_backend().compiles:
        assert (first / "sim").exists()
    src.write_text(ENTITY.format(expr="a"))  # same file name, other text: built anew
    other, _ = build([src], "inv", tmp_path / "cache")
    assert other is not None and other != first
    src.write_text(ENTITY.format(expr="not"))  # a syntax error: no build, GHDL's message in the log
    bad, log = build([src], "inv", tmp_path / "cache")
    assert bad is None and "inv.vhd" in log
    assert build([src], "inv", tmp_path / "cache")[0] is None  # a failure is not cached as a success
