"""GHDL + cocotb simulation of the generated VHDL (issue 7)."""
