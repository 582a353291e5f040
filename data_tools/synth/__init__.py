"""Synthetic captures with ground truth: capsule bodies (``body``, ``capsules``, ``texture``),
camera rigs (``cameras``), ray-cast rendering (``render``), the scenes (``paper_cg``,
``humanoid``; by name in ``registry``), how a scene is written (``scene``), ground-truth measures
(``measure``), composites for mask ground truth (``composite``) and modelled reconstruction
defects (``observe``)."""
