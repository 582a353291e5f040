"""The HTML report of a run (`mvcap report`): one module per kind of figure, drawn headless with
matplotlib's Agg canvas and Open3D ray casting; :mod:`data_tools.report.build` assembles them and
:mod:`data_tools.report.page` writes the page."""
