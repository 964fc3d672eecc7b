"""Chapter 3 neural-network + RISE controller for the OCTARM continuum arm (Braganza 2007)."""
