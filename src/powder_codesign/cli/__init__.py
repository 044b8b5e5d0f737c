"""The ``powder-codesign`` command line (SPEC §8)."""
