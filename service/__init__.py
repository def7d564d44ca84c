"""The antid HTTP service: ``create_app(Settings(...))``, run by ``antid serve``."""
from .app import create_app
from .config import Settings

__all__ = ["Settings", "create_app"]
