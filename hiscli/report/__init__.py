"""Report layer: output folders, provenance, tables and figures.  Numerics never import from here."""
