"""Synthetic captures with ground truth: capsule bodies (``body``, ``texture``; their geometry
is tracking/capsules.py), camera rigs (``cameras``), ray-cast rendering (``render``), the scenes
(``paper_cg``, ``humanoid``, ``bvh_scene`` with ``mocap``, ``legs``; by name in ``registry``),
how a scene is written (``scene``, ``write``), ground-truth measures (``measure``), composites
for mask ground truth (``composite``) and modelled reconstruction defects (``observe``)."""
