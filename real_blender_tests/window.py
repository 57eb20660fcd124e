"""The real program's window under Xvfb, for the window tests: start it,
ask its driver script (scripts/window_driver.py) questions, take
screenshots (ImageMagick's ``import -window root``: Blender's own screenshot
is black there), read them with tesseract, and send real X events with
xdotool. Every program runs inside the Debian root (real_blender --exec).
"""

from __future__ import annotations

import difflib
import json
import os
import re
import subprocess
import tempfile
import time
from dataclasses import dataclass

import numpy as np
from PIL import Image, ImageFilter, ImageOps

from conftest import REAL, SCRIPTS, USER_DIR

SCREEN = (1280, 1600)   # tall enough for the whole panel with every sub-panel open
PSM = "4"  # a block of text lines; "11" (sparse text) is the second reading
OCR_SCALE = 2           # the UI's 11 px text, enlarged for tesseract


@dataclass
class Word:
    text: str
    left: int     # screen pixels, y from the top
    top: int
    width: int
    height: int
    line: tuple   # (block, paragraph, line): words of one text line share it

    @property
    def centre(self):
        return self.left + self.width // 2, self.top + self.height // 2


def words_of(text: str) -> list[str]:
    """The words a label's text is checked by: letters and digits, lower case."""
    return [w for w in re.findall(r"[A-Za-z0-9]+", text.lower()) if len(w) >= 2 or w.isdigit()]


class Window:
    def __init__(self, out_dir):
        self.out_dir = out_dir
        os.makedirs(out_dir, exist_ok=True)
        self.control = tempfile.mkdtemp(prefix="shading_lab_window_")
        self.n = 0
        self.procs = []
        self.env = dict(os.environ, BLENDER_USER_RESOURCES=USER_DIR)
        read, write = os.pipe()
        xvfb = subprocess.Popen([REAL, "--exec", "Xvfb", "-displayfd", str(write), "-screen", "0",
                                 f"{SCREEN[0]}x{SCREEN[1]}x24", "-nolisten", "tcp"],
                                pass_fds=(write,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                env=self.env, start_new_session=True)
        self.procs.append(xvfb)
        os.close(write)
        with os.fdopen(read) as f:
            number = f.readline().strip()
        assert number.isdigit(), "Xvfb did not start"
        self.env["DISPLAY"] = f":{number}"
        self.log = open(os.path.join(self.control, "blender.log"), "w")
        blender = subprocess.Popen([REAL, "--window-geometry", "0", "0", str(SCREEN[0]), str(SCREEN[1]),
                                    "--python", os.path.join(SCRIPTS, "window_driver.py"), "--", self.control],
                                   stdout=self.log, stderr=subprocess.STDOUT, env=self.env,
                                   start_new_session=True)
        self.procs.append(blender)
        self.blender = blender

    def close(self):
        for proc in reversed(self.procs):
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, 15)
                except ProcessLookupError:
                    pass
                try:
                    proc.wait(10)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, 9)
        self.log.close()

    def blender_log(self):
        with open(os.path.join(self.control, "blender.log"), encoding="utf-8", errors="replace") as f:
            return f.read()[-4000:]

    # -- the driver
    def ask(self, code: str, timeout=180):
        """Run ``code`` in the program (it sets ``result``); its result once the window has drawn."""
        n = self.n
        self.n += 1
        tmp = os.path.join(self.control, f".cmd-{n}.py")
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(code)
        os.replace(tmp, os.path.join(self.control, f"cmd-{n}.py"))
        done = os.path.join(self.control, f"done-{n}.json")
        end = time.monotonic() + timeout
        while not os.path.exists(done):
            assert self.blender.poll() is None, "Blender ended:\n" + self.blender_log()
            assert time.monotonic() < end, "no answer from the window:\n" + self.blender_log()
            time.sleep(0.1)
        with open(done, encoding="utf-8") as f:
            answer = json.load(f)
        assert answer["error"] is None, answer["error"]
        return answer["result"]

    # -- programs of the root on this display
    def run(self, *args, timeout=120):
        proc = subprocess.run([REAL, "--exec", *map(str, args)], capture_output=True, text=True,
                              env=self.env, timeout=timeout)
        assert proc.returncode == 0, (args, proc.stderr[-2000:])
        return proc.stdout

    def screenshot(self, name) -> np.ndarray:
        """The whole screen as (H, W, 3) uint8, row 0 at the top; kept as out_dir/NAME.png."""
        path = os.path.join(self.out_dir, f"{name}.png")
        self.run("import", "-window", "root", path)
        return np.asarray(Image.open(path).convert("RGB"))

    def click(self, x, y):
        self.run("xdotool", "mousemove", x, y, "sleep", "0.3", "click", "1")

    def key(self, *keys):
        self.run("xdotool", *[a for k in keys for a in ("key", k)])

    def type(self, text):
        self.run("xdotool", "type", "--delay", "50", text)

    def ocr(self, image: np.ndarray, box, psm=PSM, scale=OCR_SCALE) -> list[Word]:
        """The words tesseract reads in ``box`` = (left, top, right, bottom) of a screenshot."""
        left, top, right, bottom = box
        # The smallest channel: white text stays white on a blue (selected) button.
        grey = image[top:bottom, left:right].min(axis=2)
        # Colour swatches (wide white blocks) blanked: beside them tesseract misses the labels.
        grey = np.where(_wide_runs(grey >= 235, 25), 0, grey).astype(np.uint8)
        # Light text on dark greys (panels, fields, buttons), greyed-out text
        # included: the brightness above the local background (the darkest
        # pixel near by) stretched, then inverted (dark text on white).
        crop = Image.fromarray(grey)
        local = np.asarray(crop.filter(ImageFilter.MinFilter(9))).astype(int)
        lift = np.clip((grey.astype(int) - local) * 3, 0, 255).astype(np.uint8)
        crop = Image.fromarray(lift).resize((crop.width * scale, crop.height * scale), Image.LANCZOS)
        crop = ImageOps.invert(crop)
        fd, path = tempfile.mkstemp(suffix=".png", dir=self.control)
        os.close(fd)
        crop.save(path)
        tsv = self.run("tesseract", path, "-", "--psm", psm, "tsv")
        os.unlink(path)
        words = []
        for row in tsv.splitlines()[1:]:
            cols = row.split("\t")
            if len(cols) < 12 or not cols[11].strip():
                continue
            l, t, w, h = (int(c) // scale for c in cols[6:10])
            words.append(Word(cols[11].strip(), left + l, top + t, w, h, tuple(cols[2:5])))
        return words


def read_whole(window, image, box, texts):
    """The texts not read whole in ``box``, and the words cut with an
    ellipsis: a first reading as text lines, then, for what it missed, one
    in tesseract's sparse-text mode, then one enlarged more."""
    words = window.ocr(image, box)
    missing, cut = missing_texts(texts, words), cut_words(words)
    for psm, scale in (("11", OCR_SCALE), ("4", OCR_SCALE + 1)):
        if not missing:
            break
        again = window.ocr(image, box, psm=psm, scale=scale)
        missing, cut = missing_texts(missing, again), cut + cut_words(again)
    return missing, cut


def _wide_runs(mask: np.ndarray, n: int) -> np.ndarray:
    """Pixels of ``mask`` (H, W) bool in a horizontal run of at least ``n`` (H, W) bool."""
    c = np.concatenate([np.zeros((mask.shape[0], 1), int), np.cumsum(mask, axis=1)], axis=1)
    full = np.zeros(mask.shape, bool)
    full[:, : mask.shape[1] - n + 1] = (c[:, n:] - c[:, :-n]) == n   # a run of n starts here
    d = np.concatenate([np.zeros((mask.shape[0], 1), int), np.cumsum(full, axis=1)], axis=1)
    lo = np.maximum(np.arange(mask.shape[1]) - n + 1, 0)
    return (d[:, np.arange(mask.shape[1]) + 1] - d[:, lo]) > 0


def sidebar_box(geometry) -> tuple:
    """The sidebar's panels in screen pixels (left, top, right, bottom), without its tab column."""
    win_h = geometry["window"]["height"]
    r = geometry["sidebar"]
    tabs = int(round(26 * geometry["ui_scale"]))
    return r["x"], win_h - (r["y"] + r["height"]), r["x"] + r["width"] - tabs, win_h - r["y"]


def panel_bottom(image, box) -> int:
    """The screen row below the last line of text in ``box`` (the panels'
    end: the viewport below them has no bright pixels), with a margin."""
    left, top, right, bottom = box
    part = image[top:bottom, left:right].min(axis=2)
    rows = np.nonzero((part > 150).sum(axis=1) > 3)[0]
    return min(bottom, top + int(rows.max()) + 60) if len(rows) else bottom


def viewport_box(geometry) -> tuple:
    win_h = geometry["window"]["height"]
    r, side = geometry["viewport"], geometry["sidebar"]
    return r["x"], win_h - (r["y"] + r["height"]), side["x"], win_h - r["y"]


def statusbar_box(geometry) -> tuple:
    """The status bar: the window's bottom strip, below the screen's areas."""
    win_h = geometry["window"]["height"]
    return 0, win_h - geometry["area"]["y"], geometry["window"]["width"], win_h


def _same(read: str, want: str) -> bool:
    """One word read by OCR against the word drawn (a letter's misreading allowed in long words)."""
    if read == want:
        return True
    return len(want) >= 5 and difflib.SequenceMatcher(None, read, want).ratio() >= 0.8


def missing_texts(texts, words: list[Word]) -> list[str]:
    """The texts (a panel's labels) not read whole in ``words``: a text is
    read when its words follow one another in the reading (a few stray
    words between them allowed: icons read as letters, a wrapped line's
    neighbours). Blender cuts a label too long for its row in the middle
    ("View transform '…olours on screen"): its middle words are not on the
    screen, and the text is missing."""
    read = [w for word in words for w in words_of(word.text)]
    stream = "".join(read)
    missing = []
    for text in texts:
        want = words_of(text)
        if not want:
            continue
        found = False
        for start, w in enumerate(read):
            if not _same(w, want[0]):
                continue
            i = 1
            for r in read[start + 1:start + len(want) + 4]:
                if i < len(want) and _same(r, want[i]):
                    i += 1
            if i == len(want):
                found = True
                break
        if not found and not _in_stream(text, stream):
            missing.append(text)
    return missing


def _squeeze(text: str) -> str:
    return "".join(words_of(text))


def _in_stream(text: str, stream: str) -> bool:
    """``text``'s letters and digits, spaces left out (OCR joins short words:
    "Nowarnings"), within the reading's, a letter in eight misread allowed."""
    want = _squeeze(text)
    n = len(want)
    if n < 4:
        return False
    for start in range(0, max(1, len(stream) - n + 1)):
        if stream[start] != want[0] and stream[start + 1:start + 2] != want[1:2]:
            continue
        if difflib.SequenceMatcher(None, stream[start:start + n], want).ratio() >= 0.875:
            return True
    return False


def cut_words(words: list[Word]) -> list[str]:
    """Words that end in an ellipsis: Blender's sign of a cut text."""
    return [w.text for w in words if w.text.endswith(("…", "...", "..»", "...»"))]
