"""The analytical model of the reference text (antenna-model.md, ch. 2).

Rigid antenna and its velocity loop (``rigid``, 2.1–2.3), finite-element model to modal
coordinates (``fem``, 2.4–2.22), modal state space and its discretisation (``modal``,
2.23–2.42), the drive (``drive``, 2.43–2.47), the velocity loop of drive and structure
(``loop``), antenna configurations (``antennas``) and the drive parameter study
(``study``, 2.5).
"""
