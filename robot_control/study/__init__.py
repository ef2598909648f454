"""Studies: many embedded runs of one scenario (sweeps, Monte Carlo, robustness maps).

A study is data in, data out (DESIGN.md, "Many runs"): a YAML file of what to vary and what
to measure (``spec``), one row per run (``metrics``) streamed to a Parquet dataset keyed by a
hash of the scenario and the values (``store``), run by a local process pool or on a Ray
cluster (``engine``), summarised and drawn with the theory on it (``plots``). Pure: no rclpy.
"""
