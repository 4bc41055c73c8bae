"""The bottom layer: definitions every other part of armbench shares.

- :mod:`~armbench.core.robots`: the robot registry (names, env ids, default task, rated payload).
- :mod:`~armbench.core.scenarios`: the named disturbance scenarios of the study and of agent training.
- :mod:`~armbench.core.seeds`: which seed ranges serve which job.
- :mod:`~armbench.core.files`: result files written whole or not at all, values made plain for JSON/YAML.
- :mod:`~armbench.core.metrics` and :mod:`~armbench.core.episodes`: tracking metrics and the episode record.
- :mod:`~armbench.core.errors`: the error of a bad input (:class:`~armbench.core.errors.UsageError`) and the
  checked argument types of the command line.

Nothing here imports another armbench package: everything else builds on it.
"""
