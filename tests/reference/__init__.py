"""Independent NumPy references, written from ../shared/guide/passes.md (they do not import clfx)."""
