#!/bin/sh
# Make sure a headless Chromium is available for the HTML report test (tests/report/).
#
# Installs Debian's `chromium` package with apt-get, but only when /usr/bin/chromium is
# missing and we run as root; otherwise it does nothing (the test then skips with a reason).
# Usage: scripts/ensure-chromium.sh
set -eu

CHROMIUM=/usr/bin/chromium

if [ -x "$CHROMIUM" ]; then
    exit 0
fi
if [ "$(id -u)" != "0" ]; then
    echo "ensure-chromium: $CHROMIUM missing and not root; the report browser test will skip" >&2
    exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
    echo "ensure-chromium: $CHROMIUM missing and apt-get unavailable; the report browser test will skip" >&2
    exit 0
fi
echo "ensure-chromium: installing Debian's chromium package" >&2
export DEBIAN_FRONTEND=noninteractive
apt-get update -q
apt-get install -y -q --no-install-recommends chromium
"$CHROMIUM" --version >&2
