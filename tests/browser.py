"""Headless Chromium (Debian's package) driven by playwright, with software WebGL."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
SOFTWARE_WEBGL = (
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--ignore-gpu-blocklist",
)
"""Chromium's flags for WebGL on the CPU (SwiftShader), as on machines without a GPU."""


@contextmanager
def chromium_page(url: str, width: int, height: int) -> Iterator[Any]:
    """A page of headless Chromium of `width` × `height` CSS px (device scale 1) at `url`."""
    from playwright.sync_api import sync_playwright

    if not shutil.which(CHROMIUM):
        raise RuntimeError(
            f"{CHROMIUM} is missing: install Debian's chromium (sh scripts/install-system-deps.sh "
            "as root does)"
        )
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=list(SOFTWARE_WEBGL))
        try:
            page = browser.new_page(viewport={"width": width, "height": height})
            page.goto(url)
            yield page
        finally:
            browser.close()


def settled_screenshot(page: Any, path: Any, timeout_s: float = 20.0) -> bytes:
    """Takes screenshots until two in a row are the same (the scene is drawn and still);
    writes the last to `path` and returns its PNG bytes."""
    import time

    deadline = time.monotonic() + timeout_s
    last = page.screenshot()
    while time.monotonic() < deadline:
        page.wait_for_timeout(400)
        shot = page.screenshot()
        if shot == last:
            break
        last = shot
    else:
        raise TimeoutError(f"the page kept changing for {timeout_s} s")
    with open(path, "wb") as file:
        file.write(last)
    return last
