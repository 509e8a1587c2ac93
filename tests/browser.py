"""A small headless-Chromium driver over the DevTools protocol, for the site tests.

It opens a page, waits for the load event and for MathJax to finish, and reports
what a reader would see: every failed request (a missing image, video, script or
style), the images and videos and whether they decoded, whether each video plays,
the math elements and whether MathJax typeset them, code blocks wider than their box,
tables wider than the text column, how far the page runs past the screen's width, the
page's heading and its "next" link.
"""

from __future__ import annotations

import base64
import json
import subprocess
import time
import urllib.request
from pathlib import Path

import websocket

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-dev-shm-usage", "--hide-scrollbars", "--mute-audio"]

# What the page shows, evaluated in the page once it has loaded and MathJax is done.
INSPECT = """(() => {
  const media = [...document.images].map(i => ({kind: 'img', src: i.getAttribute('src').slice(0, 120),
      ok: i.complete && i.naturalWidth > 0, animated: i.getAttribute('src').startsWith('data:image/gif')}));
  const videos = [...document.querySelectorAll('video')].map(v => ({kind: 'video',
      src: (v.currentSrc || '').slice(0, 120), ok: v.readyState >= 2 && !v.error}));
  const math = [...document.querySelectorAll('.math')];
  const wide = [...document.querySelectorAll('article pre')]
      .filter(p => p.scrollWidth > p.clientWidth + 2)
      .map(p => p.textContent.split('\\n').reduce((a, b) => a.length >= b.length ? a : b).slice(0, 100));
  const column = document.querySelector('article');
  const wideTables = [...document.querySelectorAll('article table')]
      .filter(t => column && t.getBoundingClientRect().width > column.clientWidth + 2)
      .map(t => `${Math.round(t.getBoundingClientRect().width)} px in a ${column.clientWidth} px column: `
                + t.innerText.slice(0, 60).replace(/\\s+/g, ' '));
  const heading = document.querySelector("article h1");
  const next = document.querySelector('a.right-next');
  return {title: document.title, media: media.concat(videos), math: math.length,
          typeset: math.filter(m => m.querySelector('mjx-container')).length,
          raw_math: math.filter(m => !m.querySelector('mjx-container')).map(m => m.textContent.slice(0, 60)),
          wide_code: wide, wide_tables: wideTables, text: document.body.innerText.length,
          heading: heading ? heading.textContent.replace(/#$/, '').trim() : '',
          next: next ? next.href : null,
          page_overflow: document.documentElement.scrollWidth - window.innerWidth};
})()"""

# Plays every <video> (muted) for a moment: did it start, and did its clock advance?
PLAY_VIDEOS = """Promise.all([...document.querySelectorAll('video')].map(v => new Promise(done => {
  const src = (v.currentSrc || '').slice(0, 60);
  const timer = setTimeout(() => done({src, played: false, why: 'no progress in 10 s'}), 10000);
  v.muted = true;
  const start = v.currentTime;
  v.play().then(() => setTimeout(() => { clearTimeout(timer); v.pause();
      done({src, played: v.currentTime > start && !v.error, controls: v.controls,
            why: v.error ? String(v.error.message) : 'its time did not advance'}); }, 800),
    err => { clearTimeout(timer); done({src, played: false, why: String(err)}); });
})))"""

WAIT_MATHJAX = """new Promise(done => {
  const start = Date.now();
  (function poll() {
    if (window.MathJax && MathJax.startup && MathJax.startup.promise) {
      MathJax.startup.promise.then(() => done(true), () => done(false));
    } else if (!document.querySelector('.math') || Date.now() - start > 20000) {
      done(!document.querySelector('.math'));
    } else { setTimeout(poll, 100); }
  })();
})"""


class Chromium:
    """One headless Chromium with one tab, driven over the DevTools protocol."""

    def __init__(self, binary: str, profile_dir: Path, width: int = 1280, height: int = 900):
        profile_dir.mkdir(parents=True, exist_ok=True)
        port_file = profile_dir / "DevToolsActivePort"
        port_file.unlink(missing_ok=True)  # left by an earlier browser on this profile
        self.process = subprocess.Popen(
            [binary, *FLAGS, "--remote-debugging-port=0", f"--user-data-dir={profile_dir}",
             f"--window-size={width},{height}", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        self.socket = None
        try:
            self._connect(binary, port_file)
        except BaseException:
            self.close()
            raise
        self.next_id, self.events = 0, []
        self.call("Page.enable")
        self.call("Network.enable")
        self.call("Runtime.enable")

    def _connect(self, binary: str, port_file: Path) -> None:
        deadline = time.monotonic() + 60
        while not port_file.exists() or not port_file.read_text().strip():
            if time.monotonic() > deadline or self.process.poll() is not None:
                raise RuntimeError(f"Chromium did not start ({binary})")
            time.sleep(0.1)
        port = int(port_file.read_text().split()[0])
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=30) as answer:
            page = next(t for t in json.load(answer) if t["type"] == "page")
        self.socket = websocket.create_connection(page["webSocketDebuggerUrl"], timeout=120,
                                                  suppress_origin=True)

    def call(self, method: str, **params):
        """Send one command and return its result, keeping the events that arrive meanwhile."""
        self.next_id += 1
        self.socket.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:
            message = json.loads(self.socket.recv())
            if message.get("id") == self.next_id:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                return message.get("result", {})
            self.events.append(message)

    def evaluate(self, expression: str):
        result = self.call("Runtime.evaluate", expression=expression, awaitPromise=True,
                           returnByValue=True)
        if "exceptionDetails" in result:
            raise RuntimeError(f"page script failed: {result['exceptionDetails']}")
        return result["result"].get("value")

    def open(self, url: str, screenshot: Path | None = None) -> dict:
        """Load ``url``; what it shows, plus its failed and external requests."""
        self.events = []
        self.call("Page.navigate", url=url)
        deadline = time.monotonic() + 60
        while not any(e.get("method") == "Page.loadEventFired" for e in self.events):
            if time.monotonic() > deadline:
                raise TimeoutError(f"{url}: no load event within 60 s")
            self.events.append(json.loads(self.socket.recv()))
        mathjax_done = self.evaluate(WAIT_MATHJAX)
        report = self.evaluate(INSPECT) | {"mathjax_done": mathjax_done}
        report["played"] = self.evaluate(PLAY_VIDEOS)
        self.call("Runtime.evaluate", expression="0")  # collect events that are still queued
        sent = {e["params"]["requestId"]: e["params"]["request"]["url"] for e in self.events
                if e.get("method") == "Network.requestWillBeSent"}
        report["failed"] = [f"{sent.get(e['params']['requestId'], '?')[:120]}: "
                            f"{e['params']['errorText']}" for e in self.events
                            if e.get("method") == "Network.loadingFailed"]
        report["failed"] += [f"{e['params']['response']['url'][:120]}: HTTP "
                             f"{e['params']['response']['status']}" for e in self.events
                             if e.get("method") == "Network.responseReceived"
                             and e["params"]["response"]["status"] >= 400]
        report["external"] = sorted({u[:120] for u in sent.values()
                                     if u.startswith(("http://", "https://"))})
        if screenshot is not None:
            shot = self.call("Page.captureScreenshot", format="png", captureBeyondViewport=False)
            screenshot.parent.mkdir(parents=True, exist_ok=True)
            screenshot.write_bytes(base64.b64decode(shot["data"]))
        return report

    def viewport(self, width: int, height: int, mobile: bool = False) -> None:
        """Lay pages out as a screen of ``width`` x ``height`` CSS pixels (a phone: mobile)."""
        self.call("Emulation.setDeviceMetricsOverride", width=width, height=height,
                  deviceScaleFactor=1, mobile=mobile)

    def close(self) -> None:
        try:
            if self.socket is not None:
                self.socket.close()
        finally:
            self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
