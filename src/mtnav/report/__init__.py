"""The paper's tables and figures from our runs: ``mtnav report PRESET`` (see :mod:`mtnav.report.build`)."""
