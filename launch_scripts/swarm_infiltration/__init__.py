"""The swarm infiltration graph's tools: ``launch`` (the episode launcher and its status line), ``view`` (the live
view), ``recording`` (recorder, replay, report, trace, renders), ``experiments`` (sweeps, campaign statistics,
plots, offline episodes), ``rl`` (the Gymnasium environment and baselines), ``faults`` (a hostile peer), and the
``swarm-infiltration`` command (:mod:`swarm_infiltration.cli`). Each subpackage imports only those before it
(tests/test_layout.py)."""
