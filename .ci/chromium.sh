#!/usr/bin/env bash
# Debian's chromium for the page's browser test (tests/test_web_browser.py, Playwright with the
# system browser: Playwright's own browser download is not reachable).
#
#   source .ci/chromium.sh     installs the `chromium` package when no chromium is on PATH
#
# Needs root and the Debian mirror when it installs; progress goes to stderr.

if [[ "${BASH_SOURCE[0]}" != "$0" ]]; then
    # Sourced: do the work in a child shell so that its `set -e` stays out of the caller's.
    bash "${BASH_SOURCE[0]}" "$@" || return 1
    return 0
fi
set -euo pipefail

say() { echo "chromium.sh: $*" >&2; }

if command -v chromium >/dev/null; then
    say "found $(chromium --version 2>/dev/null || echo chromium)"
    exit 0
fi
[[ $(id -u) -eq 0 ]] || { say "no chromium on PATH and not root: install Debian's chromium package"; exit 1; }
say "installing Debian's chromium package"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq >&2
# a font for the screenshots' text; recommends (extensions, hunspell, ...) are not needed headless
apt-get install -y -qq --no-install-recommends chromium fonts-dejavu-core >&2
command -v chromium >/dev/null || { say "chromium installed but not on PATH"; exit 1; }
say "installed $(chromium --version 2>/dev/null || echo chromium)"
