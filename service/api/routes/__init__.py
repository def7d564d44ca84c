"""One router per resource: ``health``, ``logs``, ``jobs``, ``models``."""
