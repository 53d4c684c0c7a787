"""Analyses built on the physics, below the CLI: the one settling rule, validate's plan
and judgement, analyze's report as data. numpy/scipy and ``bridge_sim.physics`` only:
never ROS, MCAP, Rerun or the CLI (``bridge_sim/analysis/ruff.toml``)."""
