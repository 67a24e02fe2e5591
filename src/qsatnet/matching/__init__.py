"""Maximum-weight matching of general graphs, compiled (imports nothing from qsatnet)."""
