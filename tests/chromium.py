"""How the browser tests and the web benchmark start Debian's Chromium (never a download).

The background-networking flags keep Chromium from calling Google's hosts, which this
kind of machine refuses (SETUP-NOTES.md).
"""

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
