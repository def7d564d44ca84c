"""antid: identification of antenna and radio-telescope servo axes from field logs."""
__version__ = "0.1.0"
