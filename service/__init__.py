"""The antid HTTP service: ``create_app(Settings(...))``, run by ``antid serve`` (``service.main.serve``)."""
from .app import create_app
from .config import Settings, load_settings
from .tables import JobState

__all__ = ["JobState", "Settings", "create_app", "load_settings"]
