"""Front ends: controllers and policies lowered to the fixed-point dataflow graph."""
