"""File formats mvcap reads and writes, each in one module, all written atomically
(:mod:`data_tools.files.atomic`)."""
