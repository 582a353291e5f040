"""Rules for what a user gives mvcap, shared by recon, tracking and data_tools (which each raise
their own error type through them): numbers finite and in range (:mod:`.numbers`), files read
regular and bounded, and names that stay inside their folder (:mod:`.files`); and the names of
the temporaries writers leave while they write, which clean-up finds (:mod:`.temporary`).
Imports nothing of mvcap."""
