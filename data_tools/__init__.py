"""mvcap data tools: capture I/O, ingest, synthetic scenes, evaluation, reports, the CLI."""
