"""The pictures of the real window in README.md and docs/first-five-minutes.md
(``make real-pictures``): the real Blender 5.2 under Xvfb, the Shading Lab
tab with every sub-panel open, before and after a press of Shade (a real
click, xdotool), cut from screenshots (``import -window root``).

Writes docs/images/real-panel.png (the sidebar at its default width) and
docs/images/real-shaded.png (the viewport and the sidebar after a Gouraud
shade into vertex colours).

Run: .venv/blender-5.3/bin/python real_blender_tests/make_window_pictures.py
"""

import os
import shutil
import sys

from PIL import Image

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from conftest import ROOT, USER_DIR  # noqa: E402
from window import Window, panel_bottom, sidebar_box  # noqa: E402
from test_real_window import shade_button  # noqa: E402

IMAGES = os.path.join(ROOT, "docs", "images")


def main():
    w = Window(os.path.join(ROOT, "out", "real-pictures"))
    try:
        geo = w.geometry = w.ask("result = geometry()")
        assert geo["sidebar_category"] == "Shading Lab", geo
        box = sidebar_box(geo)
        shot = w.screenshot("closed")
        words = w.ocr(shot, box)
        last = [x for x in words if x.text == "Run"][0]
        auto = [x for x in words if x.text == "Auto" and x.top > last.top][0]
        w.click(*auto.centre)
        w.ask("set_mode('GOURAUD', 'VERTEX_COLORS'); result = None")
        shot = w.screenshot("panel")
        bottom = panel_bottom(shot, box)
        Image.fromarray(shot[box[1] - 4:bottom, box[0]:box[2] + 26]).save(os.path.join(IMAGES, "real-panel.png"))
        words = w.ocr(shot, box)
        w.click(*shade_button(words).centre)
        w.ask("result = bpy.context.scene.shading_lab.last_object")
        shot = w.screenshot("shaded")
        # The sphere's part of the viewport and the whole sidebar beside it.
        top = box[1] - 4
        bottom = panel_bottom(shot, box)
        Image.fromarray(shot[top:bottom, 300:box[2] + 26]).save(os.path.join(IMAGES, "real-shaded.png"))
        print("wrote", os.path.join(IMAGES, "real-panel.png"), "and", os.path.join(IMAGES, "real-shaded.png"))
    finally:
        w.close()
        shutil.rmtree(USER_DIR, ignore_errors=True)


if __name__ == "__main__":
    main()
