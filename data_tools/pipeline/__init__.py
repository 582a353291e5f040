"""`mvcap recon`, `mvcap track` and `mvcap run` on an output directory: the run's
configuration (``config``), what OUT records about how it was made (``record``), its lock and
temporaries (``outdir``), the two steps (``recon_step``, ``track_step``), the whole run
(``run``) and its log (``log``)."""
