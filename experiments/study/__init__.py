"""The classical-versus-learned study (issue 6)."""
