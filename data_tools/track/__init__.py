"""The tracking step: its settings (``settings``), observations and the model from meshes
(``observations``), the loop over a sequence (``sequence``), its files (``outputs``) and what
it prints (``summary``)."""
