"""The seed plan: which random seeds each job uses, in disjoint ranges, so that no result is ever reported on a
seed that trained, tuned or selected it.

Every episode's random draws (disturbance parameters, noise samples, plant constants) come from the env's
``reset(seed=...)`` generator, so a seed fixes an episode.

| range | used by |
|---|---|
| 0 … 7 (:data:`TUNE_SEEDS`) | ``armbench tune``'s tuning seeds (default) |
| 1000 … 1004 (:data:`TUNE_HELD_OUT_SEEDS`) | ``armbench tune``'s held-out report (default) |
| [0, :data:`TRAIN_SEED_END`) = [0, 80 000) | agent training resets (drawn per episode) |
| :data:`REWARD_BASELINE_SEED0` + i = 80 000 + i | the base-alone probe of the batched env's relative reward |
| :data:`AGENT_EVAL_SEEDS` = 90 000 … 90 009 | the periodic evaluation during training (best-model selection) |
| [:data:`EVALUATE_SEED_START`, :data:`STUDY_EVAL_SEED0`) = [95 000, 100 000) | ``armbench evaluate``, benchmarks |
| :data:`STUDY_EVAL_SEED0` + i = 100 000 + i | the study's evaluation cells (the same for every controller: paired) |
| :data:`STUDY_TUNE_SEED0` + i = 200 000 + i | the study's tuning jobs |
| :data:`STUDY_TUNE_HELD_OUT0` + i = 300 000 + i | the held-out report of the study's tuning jobs |
"""

from __future__ import annotations

#: default tuning seeds and held-out seeds of ``armbench tune`` (disjoint)
TUNE_SEEDS: tuple[int, ...] = tuple(range(8))
TUNE_HELD_OUT_SEEDS: tuple[int, ...] = tuple(range(1000, 1005))
#: agent training resets draw their seeds in [0, TRAIN_SEED_END)
TRAIN_SEED_END = 80_000
#: first seed of the base-alone probe of the batched residual env's relative reward
REWARD_BASELINE_SEED0 = 80_000
#: the held-out seeds of the periodic evaluation during training (never used by training resets)
AGENT_EVAL_SEEDS: tuple[int, ...] = tuple(range(90_000, 90_010))
#: first seed of ``armbench evaluate`` and of the residual benchmark
EVALUATE_SEED_START = 95_000
#: the study: seed i of an evaluation cell, of a tuning job, of a tuning job's held-out report
STUDY_EVAL_SEED0 = 100_000
STUDY_TUNE_SEED0 = 200_000
STUDY_TUNE_HELD_OUT0 = 300_000


def check_seeds(seeds, what: str = "seeds") -> tuple[int, ...]:
    """``seeds`` as a non-empty tuple of distinct non-negative ints (``ValueError`` naming ``what`` otherwise)."""
    try:
        out = tuple(int(s) for s in seeds)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be non-negative integers, got {seeds!r}") from None
    if not out or any(s < 0 for s in out) or len(set(out)) != len(out):
        raise ValueError(f"{what} must be a non-empty list of distinct non-negative integers, got {list(seeds)!r}")
    return out


__all__ = ["AGENT_EVAL_SEEDS", "EVALUATE_SEED_START", "REWARD_BASELINE_SEED0", "STUDY_EVAL_SEED0",
           "STUDY_TUNE_HELD_OUT0", "STUDY_TUNE_SEED0", "TRAIN_SEED_END", "TUNE_HELD_OUT_SEEDS", "TUNE_SEEDS",
           "check_seeds"]
