"""Independent NumPy references, written from the formulas of each pass (they do not import clfx)."""
