"""Drive Blender's GUI as a person does, from inside it: real key presses and clicks (xdotool),
true screenshots (ImageMagick ``import -window root``), with Blender's event loop running in
between (every step is a ``bpy.app.timers`` tick; a generator yields the seconds to wait).

Blender does not tell Python where its buttons are, so they are found the way a person's eye
finds them, by pointing: the mouse moves over the region in small steps and, at each stop,
Blender is asked what is under it: ``context.property`` names a property button (data-block,
path, index), ``ui.copy_python_command_button`` the Python command of an operator button (it
copies the hovered button's command). The result is a map of every control the region shows
without scrolling, with its rectangle on screen.

Used by gui_session.py (the GUI tests) and benchmarks/live_viewport.py.
"""

import json
import os
import subprocess
import sys
import time
import traceback

import bpy

#: Seconds to let Blender handle a mouse move before asking what is under the pointer.
HOVER_WAIT = 0.05
#: Seconds between pointing and clicking, and after the click.
CLICK_WAIT = 0.15


class Driver:
    def __init__(self, out_dir):
        self.out = out_dir
        os.makedirs(out_dir, exist_ok=True)
        self.result = {"problems": [], "shots": [], "log": []}

    # --- the window --------------------------------------------------------------------------

    @property
    def window(self):
        return bpy.context.window_manager.windows[0]

    def area(self, kind):
        return next(a for a in self.window.screen.areas if a.type == kind)

    @staticmethod
    def region(area, kind):
        return next(r for r in area.regions if r.type == kind)

    def to_screen(self, x, y):
        """Window coordinates (Blender's: from the bottom left) to X screen coordinates."""
        w = self.window
        return int(w.x + x), int(w.y + w.height - y)

    # --- a person's hands and eyes -----------------------------------------------------------

    def xdo(self, *args):
        subprocess.run(["xdotool", *map(str, args)], check=True)

    def move(self, x, y):
        self.xdo("mousemove", *self.to_screen(x, y))

    def click(self, x, y, button=1):
        """Point, let Blender see the pointer over the button (it highlights it), then press
        and release: a press that arrives with the move is often lost (a generator)."""
        self.move(x, y)
        yield CLICK_WAIT
        self.xdo("click", button)
        yield CLICK_WAIT

    def key(self, name):
        self.xdo("key", name)

    def shot(self, name):
        """A true screenshot of the whole screen (what a person sees)."""
        path = os.path.join(self.out, name)
        subprocess.run(["import", "-window", "root", path], check=True)
        self.result["shots"].append(name)
        return path

    def grab(self, box):
        """The screen's raw RGB bytes inside ``box`` ("WxH+X+Y", X screen coordinates): for
        waiting until a part of the screen changes or stops changing."""
        return subprocess.run(["import", "-window", "root", "-crop", box, "rgb:-"],
                              capture_output=True, check=True).stdout

    def note(self, text):
        self.result["log"].append(f"{time.monotonic():.2f} {text}")

    def problem(self, text):
        self.result["problems"].append(text)

    # --- what is under the pointer -----------------------------------------------------------

    def probe(self, area, region):
        """What control is under the pointer in ``region``: ('prop', 'Type:path[index]'),
        ('op', 'bpy.ops.x.y(...)') or None."""
        wm = bpy.context.window_manager
        with bpy.context.temp_override(window=self.window, area=area, region=region):
            prop = bpy.context.property
            if prop is not None and prop[0] is not None:
                owner, path, index = prop
                return ("prop", f"{type(owner).__name__}:{path}" +
                        (f"[{index}]" if index not in (-1, None) else ""))
            wm.clipboard = ""
            try:
                bpy.ops.ui.copy_python_command_button()
            except RuntimeError:
                return None
            text = wm.clipboard
        return ("op", text) if text.startswith("bpy.ops.") else None

    def steady_probe(self, area, region, x, y):
        """Point at (x, y) and ask until two answers in a row agree (a generator returning the
        answer): on a busy machine Blender may not have seen the last move yet."""
        self.move(x, y)
        yield HOVER_WAIT
        last = self.probe(area, region)
        for _ in range(6):
            yield 2 * HOVER_WAIT
            hit = self.probe(area, region)
            if hit == last:
                return hit
            last = hit
        return last

    def scan(self, area, region, columns=(0.25, 0.5, 0.75), step=6, top=0, bottom=0):
        """Point at the region column by column, ``step`` px apart (a generator: yield from it).

        Stores in ``self.controls`` key → {'kind', 'x': [..], 'y': [..]} (region coordinates,
        y from the bottom) for every control found.
        """
        self.controls = controls = {}
        for fx in columns:
            x = int(region.width * fx)
            for y in range(region.height - 4 - top, 2 + bottom, -step):
                self.move(region.x + x, region.y + y)
                yield HOVER_WAIT
                hit = self.probe(area, region)
                if hit is None:
                    continue
                entry = controls.setdefault(hit[1], {"kind": hit[0], "x": [], "y": []})
                entry["x"].append(x)
                entry["y"].append(y)
        return controls

    def extent(self, area, region, key, step=6):
        """[x0, x1, y0, y1] of control ``key`` in region coordinates (a generator): its rows
        from the scan, its left and right edges by bisection along its middle row."""
        entry = self.controls[key]
        y = sorted(entry["y"])[len(entry["y"]) // 2]
        inside = entry["x"][entry["y"].index(y)]

        edges = []
        for outside in (0, region.width - 1):
            lo, hi = outside, inside  # lo: not the control, hi: the control
            while abs(hi - lo) > 1:
                mid = (lo + hi) // 2
                hit = yield from self.steady_probe(area, region, region.x + mid, region.y + y)
                if hit is not None and hit[1] == key:
                    hi = mid
                else:
                    lo = mid
            edges.append(hi)
        ys = entry["y"]
        return [min(edges), max(edges), min(ys) - step // 2, max(ys) + step // 2]

    # --- running -----------------------------------------------------------------------------

    def run(self, steps, first_wait=1.0):
        """Run the generator ``steps`` one tick at a time; write result.json and quit Blender
        when it ends (or fails: the traceback is recorded as a problem)."""
        def tick():
            try:
                wait = next(steps)
                return max(0.0, float(wait))
            except StopIteration:
                pass
            except Exception:  # noqa: BLE001 - recorded, then Blender quits
                self.problem("the GUI session stopped: " + traceback.format_exc())
            self.finish()
            return None

        bpy.app.timers.register(tick, first_interval=first_wait)

    def finish(self):
        with open(os.path.join(self.out, "result.json"), "w", encoding="utf-8") as f:
            json.dump(self.result, f, indent=1, default=str)
        sys.stdout.flush()
        bpy.ops.wm.quit_blender()
