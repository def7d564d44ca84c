"""The antid HTTP service: ``create_app(Settings(...))``, run by ``antid serve``."""
from service.app import create_app
from service.config import Settings

__all__ = ["Settings", "create_app"]
