"""fieldlogs."""
