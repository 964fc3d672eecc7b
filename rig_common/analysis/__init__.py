"""Offline analysis of recorded runs, from the bags alone (no ROS graph needed).

- :mod:`.runs`: a run directory's bags, parameter history and named-signal topics.
- :mod:`.compare`: metrics and parameter differences of several runs, overlaid plots.
- :mod:`.rerun`: open-loop re-runs of a controller core on recorded measurements (per-experiment
  each experiment declares its adapter, Experiment.rerun; chapter 2's is in wam_control).
- :mod:`.export`: any topic to a pandas DataFrame or CSV.
- :mod:`.layouts`: Foxglove layouts from a run's named signals (config/foxglove/).
- :mod:`.progress`: the progress bar of long offline jobs.
"""
