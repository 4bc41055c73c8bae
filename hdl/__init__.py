"""Fixed-point VHDL export of controllers and policies, verified in GHDL and synthesised with open tools (issue 7).

Modules: :mod:`.dag` (float dataflow graph), :mod:`.fixed` (formats, saturating quantisation), :mod:`.ranges`
(range analysis → formats), :mod:`.golden` (bit-accurate integer model), :mod:`.vhdl` (VHDL-2008 emitter),
:mod:`.sim` (GHDL + cocotb runner, testbenches, plant loop), :mod:`.synth` (ghdl/yosys/nextpnr-ecp5),
:mod:`.report`, :mod:`.export` and :mod:`.commands` (``armbench export-hdl``); front ends in :mod:`.frontends`.
"""
