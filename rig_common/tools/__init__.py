"""The tools of the shared layer: benchmark, launch plan and launch files, soak, sweep,
reports, network namespaces, the middleware floor and the recorder bench."""
