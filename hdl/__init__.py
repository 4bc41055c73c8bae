"""Fixed-point VHDL export of controllers and policies, verified in GHDL and synthesised with open tools.

Modules: :mod:`.dag` (float dataflow graph), :mod:`.fixed` (formats, saturating quantisation), :mod:`.ranges`
(range analysis → formats), :mod:`.golden` (bit-accurate integer model), :mod:`.vhdl` (VHDL-2008 emitter, the
scheduled pipeline), :mod:`.carry_save` (smc-cf's 4-cycle carry-save form), :mod:`.mlp` (the layer-structured
policy template), :mod:`.sim` (GHDL + cocotb runner, testbenches, plant loop), :mod:`.synth`
(ghdl/yosys/nextpnr-ecp5), :mod:`.report`, :mod:`.export` and :mod:`.commands` (``armbench export-hdl``); front
ends in :mod:`.frontends`.
"""
