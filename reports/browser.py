"""Open a page in headless Chromium and report what a reader would see:
whether every image loaded, what the console said, and screenshots.

Chromium is driven through the DevTools protocol over a pipe
(``--remote-debugging-pipe``: JSON messages ending in a NUL byte on file
descriptors 3 and 4), so nothing beyond the browser itself is needed (no
websocket client, no driver download) and no port is opened. Debian's
``chromium`` package is the browser (``tools/setup.sh`` installs it);
``PENUMBRA_CHROMIUM`` names another binary.

    python -m reports.browser out/smoke/report/index.html --screenshot top.png \\
        [--element scene-fig15 section.png] [--timeout 60]
"""

from __future__ import annotations

import base64
import json
import os
import select
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

BROWSERS = ("chromium", "chromium-browser")
VIEWPORT = (1400, 1000)


class BrowserError(RuntimeError):
    """No browser, or the browser did not answer in time."""


def find_chromium() -> str:
    """The Chromium binary: ``PENUMBRA_CHROMIUM``, else the first of
    ``BROWSERS`` on PATH; a BrowserError that says how to install it."""
    given = os.environ.get("PENUMBRA_CHROMIUM")
    if given:
        if shutil.which(given):
            return shutil.which(given)
        raise BrowserError(f"PENUMBRA_CHROMIUM={given!r}: no such executable")
    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    raise BrowserError("no Chromium on PATH (looked for " + ", ".join(BROWSERS) + "): run `bash tools/setup.sh`, "
                       "which installs Debian's chromium package (apt-get install chromium), or set "
                       "PENUMBRA_CHROMIUM to a Chromium binary")


@dataclass
class PageCheck:
    """What loading a page gave."""

    url: str
    images: list[dict] = field(default_factory=list)  # {"src", "complete", "naturalWidth", "naturalHeight"}
    console_errors: list[str] = field(default_factory=list)
    evaluations: dict = field(default_factory=dict)  # name -> the value of a script run in the page
    screenshots: dict = field(default_factory=dict)  # name -> path

    @property
    def broken_images(self) -> list[dict]:
        return [i for i in self.images if not i["complete"] or i["naturalWidth"] <= 0]


class _Pipe:
    """One Chromium process and its DevTools pipe."""

    def __init__(self, binary: str, profile: str, timeout: float):
        self.deadline = time.monotonic() + timeout
        to_child_r, self._to_child = os.pipe()
        self._from_child, from_child_w = os.pipe()

        args = [binary, "--headless", "--remote-debugging-pipe", "--no-sandbox", "--disable-gpu",
                "--no-first-run", "--no-default-browser-check", "--disable-extensions", "--disable-sync",
                "--disable-background-networking", "--disable-component-update", "--mute-audio",
                "--hide-scrollbars", f"--user-data-dir={profile}", "about:blank"]
        # the protocol's fixed descriptors (the browser reads commands on 3 and writes replies on 4), set by
        # a small Python trampoline: a preexec_fn is unsafe in a threaded process, and dash's redirections
        # take only one-digit descriptors
        trampoline = ("import os, sys; r, w = os.dup(int(sys.argv[1])), os.dup(int(sys.argv[2])); "
                      "os.dup2(r, 3); os.dup2(w, 4); os.set_inheritable(3, True); os.set_inheritable(4, True); "
                      "os.execv(sys.argv[3], sys.argv[3:])")
        # the browser's own log goes to a file: a pipe nobody reads would fill and stall it
        self._log = open(Path(profile) / "chromium.log", "w+b")
        self.proc = subprocess.Popen([sys.executable, "-c", trampoline, str(to_child_r), str(from_child_w), *args],
                                     stdin=subprocess.DEVNULL, stdout=self._log, stderr=self._log,
                                     pass_fds=(to_child_r, from_child_w))
        os.close(to_child_r)
        os.close(from_child_w)
        self._buffer = b""
        self._next_id = 0
        self.events: list[dict] = []

    def _left(self) -> float:
        left = self.deadline - time.monotonic()
        if left <= 0:
            raise BrowserError("Chromium did not answer before the timeout")
        return left

    def send(self, method: str, params: dict | None = None, session: str | None = None) -> dict:
        self._next_id += 1
        message = {"id": self._next_id, "method": method, "params": params or {}}
        if session:
            message["sessionId"] = session
        os.write(self._to_child, json.dumps(message).encode() + b"\0")
        while True:
            reply = self._read()
            if reply.get("id") == self._next_id:
                if "error" in reply:
                    raise BrowserError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            self.events.append(reply)

    def _read(self) -> dict:
        while b"\0" not in self._buffer:
            ready, _, _ = select.select([self._from_child], [], [], self._left())
            if not ready:
                continue
            chunk = os.read(self._from_child, 1 << 20)
            if not chunk:
                self._log.seek(0)
                log = self._log.read().decode(errors="replace")[-2000:]
                raise BrowserError(f"Chromium closed its pipe (exit {self.proc.poll()}): {log}")
            self._buffer += chunk
        message, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(message)

    def wait_for(self, method: str, session: str) -> dict:
        for i, e in enumerate(self.events):
            if e.get("method") == method and e.get("sessionId") == session:
                return self.events.pop(i)
        while True:
            e = self._read()
            if e.get("method") == method and e.get("sessionId") == session:
                return e
            self.events.append(e)

    def close(self) -> None:
        try:
            os.write(self._to_child, json.dumps({"id": 0, "method": "Browser.close"}).encode() + b"\0")
        except OSError:
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        for fd in (self._to_child, self._from_child):
            try:
                os.close(fd)
            except OSError:
                pass
        self._log.close()


IMAGES_JS = ("JSON.stringify(Array.from(document.images).map(function (i) { return {src: i.getAttribute('src'), "
             "complete: i.complete, naturalWidth: i.naturalWidth, naturalHeight: i.naturalHeight}; }))")


def _console_errors(events: list[dict], session: str) -> list[str]:
    """Errors a reader's console would show: console.error/assert calls,
    uncaught exceptions, and the browser's own error entries (a resource
    that failed to load, a blocked request)."""
    out = []
    for e in events:
        if e.get("sessionId") != session:
            continue
        p = e.get("params", {})
        if e.get("method") == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
            out.append("console." + p["type"] + ": " + " ".join(str(a.get("value", a.get("description", "")))
                                                                 for a in p.get("args", [])))
        elif e.get("method") == "Runtime.exceptionThrown":
            d = p.get("exceptionDetails", {})
            out.append("exception: " + str(d.get("exception", {}).get("description") or d.get("text")))
        elif e.get("method") == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
            entry = p["entry"]
            out.append(f"{entry.get('source')}: {entry.get('text')} {entry.get('url', '')}".strip())
    return out


def check_page(page: str | Path, screenshot: str | Path | None = None, elements: dict | None = None,
               evaluate: dict | None = None, timeout: float = 60.0,
               viewport: tuple[int, int] = VIEWPORT) -> PageCheck:
    """Load ``page`` (a file) in headless Chromium; wait for its load event;
    run each script of ``evaluate`` (name -> JavaScript expression whose
    value is JSON-serializable); list the page's images and console errors;
    save a screenshot of the viewport's top to ``screenshot`` and one per
    ``elements`` entry (CSS selector -> path) of that element.
    Raises BrowserError if Chromium is missing or does not answer within
    ``timeout`` seconds."""
    binary = find_chromium()
    url = Path(page).resolve().as_uri()
    check = PageCheck(url)
    with tempfile.TemporaryDirectory(prefix="penumbra-chromium-") as profile:
        pipe = _Pipe(binary, profile, timeout)
        try:
            target = pipe.send("Target.createTarget", {"url": "about:blank"})["targetId"]
            session = pipe.send("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
            for domain in ("Page", "Runtime", "Log"):
                pipe.send(f"{domain}.enable", session=session)
            pipe.send("Emulation.setDeviceMetricsOverride", {"width": viewport[0], "height": viewport[1],
                                                             "deviceScaleFactor": 1, "mobile": False},
                      session=session)
            pipe.send("Page.navigate", {"url": url}, session=session)
            pipe.wait_for("Page.loadEventFired", session)

            def value(expression: str):
                result = pipe.send("Runtime.evaluate", {"expression": expression, "returnByValue": True,
                                                        "awaitPromise": True}, session=session)
                if "exceptionDetails" in result:
                    raise BrowserError(f"script failed in the page: {result['exceptionDetails']}")
                return result.get("result", {}).get("value")

            check.images = json.loads(value(IMAGES_JS))
            for name, expression in (evaluate or {}).items():
                check.evaluations[name] = value(expression)

            def shoot(path, clip=None):
                params = {"format": "png", "captureBeyondViewport": clip is not None}
                if clip:
                    params["clip"] = {**clip, "scale": 1}
                data = pipe.send("Page.captureScreenshot", params, session=session)["data"]
                Path(path).parent.mkdir(parents=True, exist_ok=True)
                Path(path).write_bytes(base64.b64decode(data))
                return str(path)

            if screenshot:
                value("window.scrollTo(0, 0)")
                check.screenshots["top"] = shoot(screenshot)
            for selector, path in (elements or {}).items():
                rect = value(f"(function () {{ var e = document.querySelector({json.dumps(selector)}); if (!e) "
                             "return null; var r = e.getBoundingClientRect(); return {x: r.left + window.scrollX, "
                             "y: r.top + window.scrollY, width: Math.min(r.width, 4000), "
                             "height: Math.min(r.height, 6000)}; })()")
                if rect is None:
                    raise BrowserError(f"{page}: no element matches {selector!r}")
                check.screenshots[selector] = shoot(path, rect)
            check.console_errors = _console_errors(pipe.events, session)
        finally:
            pipe.close()
    return check


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="python -m reports.browser", description=__doc__.split("\n\n")[0])
    ap.add_argument("page")
    ap.add_argument("--screenshot", help="PNG of the page's top")
    ap.add_argument("--element", nargs=2, action="append", default=[], metavar=("SELECTOR", "PNG"),
                    help="PNG of the element a CSS selector picks (repeatable)")
    ap.add_argument("--timeout", type=float, default=60.0)
    args = ap.parse_args(argv)
    try:
        check = check_page(args.page, args.screenshot, dict(args.element), timeout=args.timeout)
    except BrowserError as exc:
        print(f"penumbra: error: {exc}")
        return 2
    print(f"{len(check.images)} images, {len(check.broken_images)} not loaded; "
          f"{len(check.console_errors)} console errors")
    for i in check.broken_images:
        print(f"  not loaded: {i['src']}")
    for e in check.console_errors:
        print(f"  console: {e}")
    for name, path in check.screenshots.items():
        print(f"  screenshot {name}: {path}")
    return 0 if not check.broken_images and not check.console_errors else 1


if __name__ == "__main__":
    raise SystemExit(main())
