"""Identification of a model from measured input/output records.

The pipeline (``pipeline``): FRF (``frf``), subspace pole candidates (``subspace``,
PO-MOESP), frequency-domain maximum-likelihood refinement (``refine``, with its
Levenberg–Marquardt solver ``levmar``), real modal form (``modalform``); grey-box fits of
physical parameters (``greybox``, ``drivefit``, ``twomass``) and the inverse dynamic
model of a robot axis (``inverse_dynamics``).
"""
