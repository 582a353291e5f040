"""A run against ground truth: the measures (``measures``), the paper's four trackers run on
the same meshes (``methods``), eval.json's content (``evaluate``) and its CSV tables
(``tables``)."""
