"""The observatory's web page, served by ``antid serve`` itself: ``router`` (pages, login,
static files) and ``session`` (the signed session cookie and its cross-site rules)."""
