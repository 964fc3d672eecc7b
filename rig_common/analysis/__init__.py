"""Offline analysis of recorded runs, from the bags alone (no ROS graph needed).

- :mod:`.runs`: a run directory's bags, parameter history and named-signal topics.
- :mod:`.compare`: metrics and parameter differences of several runs, overlaid plots.
- :mod:`.rerun`: open-loop re-runs of a controller core on recorded measurements (per-experiment
  adapters register there; :mod:`.rerun_chapter2` is chapter 2's).
- :mod:`.export`: any topic to a pandas DataFrame or CSV.
- :mod:`.layouts`: Foxglove layouts from a run's named signals (config/foxglove/).
- :mod:`.progress`: the progress bar of long offline jobs.
"""
