"""A served page in headless Chromium, driven by Playwright: its screenshot and its scene tree as
text. The browser test checks both; the screenshot in docs/viewer.md is made the same way:

    python -m colmar.view.browser URL OUT.png "READY TEXT"

Debian's chromium is used (Playwright's own browser download is never needed). Without a GPU it
renders WebGL with SwiftShader, whose warning toast is closed before the screenshot.
"""

from __future__ import annotations

import sys
from pathlib import Path

CHROMIUM_ARGS = ("--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader")
WINDOW = {"width": 1280, "height": 800}


def screenshot_page(chromium: str, url: str, out: str | Path, ready_text: str,
                    timeout_s: float = 45.0) -> tuple[Path, str]:
    """(the PNG written to `out`, the text of viser's scene tree) of the page at `url`, once
    `ready_text` shows in its GUI (the page has been built and sent)."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=chromium, args=list(CHROMIUM_ARGS))
        try:
            page = browser.new_page(viewport=WINDOW)
            page.goto(url)
            page.get_by_text(ready_text).first.wait_for(timeout=timeout_s * 1000)
            page.wait_for_timeout(2000)  # the splats' sort and the images' decode finish a frame or two later
            for close in page.locator(".mantine-Notification-closeButton").all():
                close.click()
            page.screenshot(path=str(out))
            page.locator(".mantine-ActionIcon-root").nth(1).click()  # the panel's settings: the scene tree
            page.get_by_text("Scene tree").first.wait_for(timeout=timeout_s * 1000)
            body = page.locator("body").inner_text()
            tree = body[body.find("Scene tree"):]
        finally:
            browser.close()
    return Path(out), tree


if __name__ == "__main__":
    import shutil

    shot, _ = screenshot_page(shutil.which("chromium") or "/usr/bin/chromium", *sys.argv[1:4])
    print(f"wrote {shot}")
