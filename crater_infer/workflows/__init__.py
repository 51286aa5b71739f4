"""Workflows: what the commands do from end to end, built on the layers below. The report
(``report``, its HTML ``pages``), many campaigns at once (``batch``), simulation-based
calibration (``calibrate``), the design of the next impacts (``design``) and the table of
predictions (``predict_table``)."""
