"""The robots as data, below everything else: the Barrett WAM's published numbers, its DH
tables, URDFs and planar mappings (wam_model.py, urdf/, README_wam.md for where each number
comes from). Plain numpy; imports nothing of the project. The controllers take their nominal
models from here and the simulators build their arms from here."""
