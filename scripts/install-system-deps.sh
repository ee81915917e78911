#!/bin/sh
# Installs the Debian packages hoic needs, when they are missing: EGL for offscreen rendering,
# and Chromium for the tests that open the browser viewer (driven by playwright, which then
# downloads no browser of its own). As root it installs them with apt-get; otherwise it says
# what to install and carries on.
set -eu
PACKAGES="libegl1 libegl-mesa0 libgl1-mesa-dri chromium"

command -v dpkg-query >/dev/null 2>&1 || {
    echo "hoic: not a Debian-based system; make sure EGL (Mesa) is installed for rendering,"
    echo "      and Chromium (as chromium on the PATH) for the browser tests."
    exit 0
}
missing=""
for pkg in $PACKAGES; do
    status=$(dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null || true)
    case "$status" in
        *"install ok installed"*) ;;
        *) missing="$missing $pkg" ;;
    esac
done
[ -z "$missing" ] && exit 0

if [ "$(id -u)" = "0" ]; then
    echo "hoic: installing$missing (offscreen rendering, browser tests)"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends $missing
else
    echo "hoic: offscreen rendering and the browser tests need the Debian packages:$missing"
    echo "      install them with: sudo apt-get install$missing"
fi
