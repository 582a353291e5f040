"""The capture directory: loading and validating it (:mod:`~data_tools.capture.load`), choosing
frames (:mod:`~data_tools.capture.selection`) and summarising it
(:mod:`~data_tools.capture.summary`)."""
