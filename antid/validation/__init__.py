"""Validation of a model against held-out data: the Kalman-filter state estimator
(``kalman``), metrics and the verdict (``verdict``)."""
