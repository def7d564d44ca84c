"""The HTTP API's routes (one router per resource, ``routes/``) and their dependencies (``deps``)."""
