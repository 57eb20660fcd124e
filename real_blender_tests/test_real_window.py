"""The panel in a real window: the real Blender under Xvfb, read with
tesseract, pressed with xdotool (window.py). The window's state is set up by
scripts/window_driver.py; every press of a button is a real X event.

The screenshots are kept in out/real-window/ (the last run's)."""

import os

import numpy as np
import pytest

from conftest import ROOT
from window import Window, missing_texts, panel_bottom, read_whole, sidebar_box, viewport_box

MODES = ("FLAT", "GOURAUD", "PHONG", "AUTO")
TARGETS = ("VERTEX_COLORS", "TEXTURE", "RENDER")
OUT = os.path.join(ROOT, "out", "real-window")


@pytest.fixture(scope="module")
def window(real_blender):
    w = Window(OUT)
    try:
        geo = w.ask("result = geometry()")
        assert geo["sidebar_category"] == "Shading Lab", geo
        assert geo["sidebar"]["width"] > 100, geo
        w.geometry = geo
        yield w
    finally:
        w.close()


def not_black(image, box):
    left, top, right, bottom = box
    part = image[top:bottom, left:right].astype(float)
    return part.std() > 10 and part.max() > 150


def find_word(words, text, below=None):
    hits = [w for w in words if w.text.strip(".,:;'\"‘’|").lower() == text.lower()
            and (below is None or w.top > below)]
    assert hits, (text, [w.text for w in words])
    return hits


def shade_button(words):
    """The Shade button's word: not the one of "Show After Shade"."""
    hits = [w for w in find_word(words, "Shade")
            if not any(o.line == w.line and o.text in ("Show", "After") for o in words)]
    assert len(hits) == 1, [w.text for w in words]
    return hits[0]


def open_auto_subpanel(window):
    """The Auto sub-panel is closed by default: a click on its header opens it."""
    shot = window.screenshot("auto-closed")
    words = window.ocr(shot, sidebar_box(window.geometry))
    last = find_word(words, "Run")[0]
    header = find_word(words, "Auto", below=last.top)[0]
    window.click(*header.centre)
    window.ask("result = None")


def check_panel(window, mode, target, name):
    """Set the mode and target, screenshot the window, and read the sidebar:
    the layout recorder's texts (drawn for the sidebar's width) that OCR
    does not read whole, and the words cut with an ellipsis. A text missed
    by the first reading gets a second (tesseract's sparse-text mode)."""
    expected = window.ask(f"set_mode({mode!r}, {target!r}); result = expected_labels()")
    shot = window.screenshot(name)
    box = sidebar_box(window.geometry)
    assert not_black(shot, box), "the sidebar is black"
    box = box[:3] + (panel_bottom(shot, box),)
    texts = [t for panel in expected.values() for t in panel["texts"]]
    missing, cut = read_whole(window, shot, box, texts)
    return expected, texts, missing, cut


def test_every_mode_and_target_shows_every_label_whole(window):
    open_auto_subpanel(window)
    problems = {}
    for mode in MODES:
        for target in TARGETS:
            expected, texts, missing, cut = check_panel(window, mode, target,
                                                        f"panel-{mode.lower()}-{target.lower()}")
            # Every panel is there, open (its labels are read), and nothing is cut.
            assert {"SHADINGLAB_PT_main", "SHADINGLAB_PT_coefficients", "SHADINGLAB_PT_lights",
                    "SHADINGLAB_PT_output", "SHADINGLAB_PT_last_run", "SHADINGLAB_PT_auto"} <= set(expected)
            assert len(texts) > 20
            if missing or cut:
                problems[(mode, target)] = {"missing or cut": missing, "ellipsis": cut}
    assert not problems, problems


def test_the_cut_line_check_fails_on_a_message_known_to_be_too_long(window):
    """A label drawn as one row, as the panel drew its view-transform message
    before it wrapped: Blender cuts it, and the check says so."""
    long = "View transform 'Filmic' alters the colours on screen, and this row is far too long"
    window.ask(
        "class SHADINGLAB_PT_test_long(bpy.types.Panel):\n"
        "    bl_label = 'Too Long'\n"
        "    bl_space_type, bl_region_type, bl_category = 'VIEW_3D', 'UI', 'Shading Lab'\n"
        "    def draw(self, context):\n"
        f"        self.layout.label(text={long!r}, icon='INFO')\n"
        "bpy.utils.register_class(SHADINGLAB_PT_test_long)\n"
        "result = None\n")
    try:
        shot = window.screenshot("too-long")
        words = window.ocr(shot, sidebar_box(window.geometry))
        assert find_word(words, "Long")  # the test panel is on the screen
        assert missing_texts([long], words) == [long]
        # The same check finds the panel's own wrapped messages whole.
        assert missing_texts(["Lights: All Visible uses every visible light"], words) == []
    finally:
        window.ask("bpy.utils.unregister_class(bpy.types.SHADINGLAB_PT_test_long); result = None")


def sphere_state(window):
    return window.ask(
        "obj = bpy.data.objects['Sphere']\n"
        "result = {'attribute': obj.data.attributes.get('ShadingLab') is not None,\n"
        "          'objects': sorted(o.name for o in bpy.data.objects),\n"
        "          'kd': bpy.context.scene.shading_lab.kd,\n"
        "          'live': bpy.context.scene.shading_lab.live_update}\n")


def test_shade_press_status_report_undo_and_live_update(window):
    window.ask("bpy.context.scene.shading_lab.kd = 0.7; set_mode('GOURAUD', 'VERTEX_COLORS'); result = None")
    before = sphere_state(window)
    assert not before["attribute"] and not before["live"]
    geo = window.geometry
    shot = window.screenshot("before-shade")
    words = window.ocr(shot, sidebar_box(geo))
    view0 = shot.copy()
    window.click(*shade_button(words).centre)
    state = sphere_state(window)
    shot = window.screenshot("after-shade")
    # The operator's report. Blender's status bar showed no banner under Xvfb:
    # the report is read in the Info editor, shown for a moment in the 3D View's area.
    window.ask("area = view3d()[0]; area.type = 'INFO'; result = None")
    try:
        info = window.screenshot("info")
        report = " ".join(w.text for w in window.ocr(info, (0, 40, geo["window"]["width"] // 2,
                                                           geo["window"]["height"] - 30)))
    finally:
        window.ask("area = bpy.context.window_manager.windows[0].screen.areas[0]; area.type = 'VIEW_3D';"
                   " result = None")
    assert "Shaded 'Sphere' (Gouraud, 528 triangles)" in report.replace("’", "'").replace("‘", "'"), report
    last_run = window.ask("result = expected_labels()['SHADINGLAB_PT_last_run']['texts']")
    assert "Object: Sphere" in last_run and "Triangles: 528" in last_run, last_run
    assert read_whole(window, shot, sidebar_box(geo), [t for t in last_run if not t.startswith("Time")]) \
        == ([], []), last_run
    assert state["attribute"], state
    # The viewport shows the result (Show After Shade): the sphere's pixels changed.
    vbox = viewport_box(geo)
    assert not_black(shot, vbox)
    changed = np.abs(shot.astype(int) - view0.astype(int))[vbox[1]:vbox[3], vbox[0]:vbox[2]].max(axis=2) > 24
    assert changed.mean() > 0.01, changed.mean()

    # Ctrl+Z over the viewport: the scene is as before.
    window.run("xdotool", "mousemove", (vbox[0] + vbox[2]) // 2, (vbox[1] + vbox[3]) // 2)
    window.key("ctrl+z")
    window.ask("result = None")
    undone = sphere_state(window)
    assert undone == before, (undone, before)

    # Live Update: a click on its toggle, then Kd typed into its field (both
    # where the first reading found them: the rows above Last Run stay put).
    live = find_word(words, "Live")[0]
    kd_label = find_word(words, "Kd")[0]
    window.click(*live.centre)
    assert sphere_state(window)["live"]
    window.ask("result = None")
    shot = window.screenshot("live-on")
    field_x = (kd_label.left + kd_label.width + sidebar_box(geo)[2]) // 2 + 20
    lit = shot.copy()
    window.run("xdotool", "mousemove", field_x, kd_label.centre[1], "sleep", "0.3", "click", "--repeat", "2",
               "--delay", "80", "1")
    window.key("ctrl+a")
    window.type("0.15")
    window.key("Return")
    window.ask("result = None")
    state = sphere_state(window)
    assert state["kd"] == pytest.approx(0.15), state
    window.ask("result = None")
    shot = window.screenshot("live-kd")
    part = (slice(vbox[1], vbox[3]), slice(vbox[0], vbox[2]))
    diff = np.abs(shot[part].astype(int) - lit[part].astype(int)).max(axis=2)
    darker = shot[part].astype(int).sum(axis=2) < lit[part].astype(int).sum(axis=2) - 24
    assert (diff > 24).mean() > 0.01 and darker.mean() > 0.01, ((diff > 24).mean(), darker.mean())
