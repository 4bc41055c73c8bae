"""Experiments: the classical-versus-learned study (:mod:`~armbench.experiments.study`, the main job), the seed
papers' reproductions (:mod:`~armbench.experiments.reproduce`) and the demo."""
