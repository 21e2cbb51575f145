#!/bin/sh
# Install the Debian packages the test suite runs for real, when they are missing:
# redis-server (Celery broker in the scale-out tests) and chromium (browser tests).
# Usage: scripts/system-packages.sh [extra-package ...]
set -eu
# Extra package names on the command line are installed too when missing (`make bench` adds wrk).
missing=""
command -v redis-server >/dev/null 2>&1 || missing="$missing redis-server"
[ -x /usr/bin/chromium ] || missing="$missing chromium"
for package in "$@"; do
  command -v "$package" >/dev/null 2>&1 || missing="$missing $package"
done
[ -z "$missing" ] && exit 0
echo "installing Debian packages:$missing"
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
# shellcheck disable=SC2086
$SUDO apt-get install -y -qq --no-install-recommends $missing
