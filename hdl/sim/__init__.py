"""GHDL + cocotb simulation of the generated VHDL."""
