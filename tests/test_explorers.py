"""The website's explorers (issue 24): the static pages move, offline, and show the package's numbers.

In chromium, on the built book (the session's ``built_book``, or the folder named by
``SCOOTER_SITE`` for a site built beforehand), with every request outside the site
aborted: each of the four chapters has its explorer; moving a control changes the drawn
pixels; no console errors; the mode-shape animation plays with frames that differ; the
numbers drawn for a grid point picked at random equal a fresh ``simulate`` /
``linearise`` / control design at that point to the plotted precision
(:data:`scooter.faces.explorers.SIGNIFICANT` digits). Each explorer is checked at 1280 px
in light mode and at 390 px in dark mode (its column and its dark restyling); with
``SCOOTER_SCREENSHOTS=1`` it is shot in both into ``screenshots/explorers/``, with the load
times, for a human to look at.
"""

import json
import math
import os
import random
import time
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from scooter.toolkit.constraints import baumgarte_decay

ROOT = Path(__file__).resolve().parents[1]
SHOTS = ROOT / "screenshots" / "explorers"
#: Screenshots for a human reader (``SCOOTER_SCREENSHOTS=1``); the checks never need them.
SCREENSHOTS = os.environ.get("SCOOTER_SCREENSHOTS", "").strip() not in ("", "0")
CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-quic",
        "--disable-component-update", "--disable-sync", "--no-first-run"]
HARMLESS = ("Got invalid theme mode",)
#: The explorers: page, plotly div id.
EXPLORERS = {
    "baumgarte": ("book/05_baumgarte", "explorer-baumgarte"),
    "scenarios": ("book/08_simulations", "explorer-scenarios"),
    "stability": ("book/09_stability", "explorer-stability"),
    "modes-bicycle": ("book/09_stability", "explorer-modes-benchmark-bicycle"),
    "modes-scooter": ("book/09_stability", "explorer-modes-scooter"),
    "control": ("book/11_control", "explorer-control"),
}
#: Relative error of a number rounded to 4 significant digits is at most 5e-4.
RTOL = 6e-4
RNG = random.Random()  # a fresh grid point every run; the failure message names it


# -- without a browser --------------------------------------------------------------------
@pytest.mark.parametrize("alpha, beta", [(0.0, 0.0), (5.0, 0.0), (1.0, 5.0), (5.0, 5.0),
                                         (50.0, 5.0), (0.0, 20.0)])
def test_baumgarte_decay_solves_the_error_equation(alpha, beta):
    """The closed form against C'' + 2 alpha C' + beta^2 C = 0 integrated from C = 1, C' = 0."""
    t = np.linspace(0.0, 1.0, 201)
    sol = solve_ivp(lambda _t, y: [y[1], -2 * alpha * y[1] - beta**2 * y[0]], (0, 1), [1.0, 0.0],
                    t_eval=t, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(baumgarte_decay(alpha, beta, t), sol.y[0], atol=1e-8)


def test_grid_data_survive_the_text_cache(tmp_path, monkeypatch):
    """The grids are cached as JSON text (no pickle): arrays of floats with NaN and
    infinities, complex roots, object arrays and nested lists come back with the same
    dtypes, shapes and values, the same on a miss as on a hit."""
    from scooter.analysis import explorer_grids
    monkeypatch.setenv("SCOOTER_CACHE_DIR", str(tmp_path / "cache"))
    data = {"t": np.linspace(0.0, 1.0, 5), "fell": np.array([np.nan, 2.5, np.inf, -np.inf]),
            "roots": np.array([[1 + 2j, -3.5 + 0j], [complex(np.nan, 1.0), 0j]]),
            "names": np.array(["weave", None, 1.5], dtype=object), "n": np.arange(6).reshape(2, 3),
            "label": "nan-free text", "nested": [(1, 2.0), {"x": np.float64(0.25)}]}
    calls = []

    def compute():
        calls.append(1)
        return data

    miss = explorer_grids._cached("explorer-test", ["roundtrip"], compute)
    hit = explorer_grids._cached("explorer-test", ["roundtrip"], compute)
    assert len(calls) == 1, "the second call must come from the cache"
    for got in (miss, hit):
        for name in ("t", "fell", "roots", "n"):
            assert got[name].dtype == data[name].dtype and got[name].shape == data[name].shape
            np.testing.assert_array_equal(got[name], data[name])
        assert list(got["names"]) == ["weave", None, 1.5] and got["names"].dtype == object
        assert got["label"] == "nan-free text"
        assert got["nested"] == [[1, 2.0], {"x": 0.25}]
    assert not list((tmp_path / "cache").glob("*.pkl"))


# -- the site -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def site(request):
    folder = os.environ.get("SCOOTER_SITE")
    if folder:
        return Path(folder)
    returncode, _log, html = request.getfixturevalue("built_book")
    assert returncode == 0, "the book did not build"
    return html


@pytest.fixture(scope="module")
def browser():
    if not Path(CHROMIUM).exists():
        pytest.skip(f"no chromium at {CHROMIUM}")
    playwright = pytest.importorskip("playwright.sync_api")
    with playwright.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


_TIMES = {}


def open_explorer(browser, site, key, width=1280, dark=False):
    """The page of explorer ``key`` with its figure drawn; (page, problems, blocked requests)."""
    page_name, div = EXPLORERS[key]
    page = browser.new_page(viewport={"width": width, "height": 900})
    page.set_default_timeout(180000)  # a loaded 2-core machine draws 3-D slowly
    problems, blocked = [], []
    root = site.resolve().as_uri()

    def route(r):
        if r.request.url.startswith(root + "/"):
            r.continue_()
        else:
            blocked.append(r.request.url)
            r.abort()

    page.route("**/*", route)
    page.on("console", lambda m: m.type == "error" and not any(h in m.text for h in HARMLESS)
            and problems.append(f"console: {m.text}"))
    page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
    # what the page had when its parsing ended: plotly.js must not be among it (it is loaded
    # after the load event, so that the text and math do not wait for it)
    page.add_init_script("document.addEventListener('DOMContentLoaded', () => {"
                         " window.__plotly_at_dcl = typeof window.Plotly; })")
    if dark:
        # pydata-sphinx-theme 0.17 keeps the reader's choice under "mode"
        page.add_init_script("localStorage.setItem('mode', 'dark'); localStorage.setItem('theme', 'dark')")
    start = time.perf_counter()
    page.goto((site / f"{page_name}.html").as_uri(), wait_until="load")
    # a figure is drawn when the reader comes near it (the loader marks it data-drawn); a 3-D
    # one keeps the page busy for seconds (a click would wait behind it)
    page.locator(f"#{div}").scroll_into_view_if_needed()
    page.wait_for_selector(f"#{div}[data-drawn] .main-svg", state="attached")
    _TIMES[(key, width, dark)] = round(time.perf_counter() - start, 2)
    return page, problems, blocked


#: JavaScript: an array of a trace as a plain list; plotly.py sends numpy arrays as base64
#: ``{dtype, bdata}``, which plotly.js decodes when drawing.
DECODE = """const dec = (a) => {
  if (!a) return [];
  if (a.bdata !== undefined) {
    const bin = atob(a.bdata), buf = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) buf[i] = bin.charCodeAt(i);
    const T = {f8: Float64Array, f4: Float32Array, i1: Int8Array, u1: Uint8Array, i2: Int16Array,
               u2: Uint16Array, i4: Int32Array, u4: Uint32Array}[a.dtype];
    return Array.from(new T(buf.buffer));
  }
  return Array.from(a);
};"""


def figure_data(page, div):
    """The traces of the figure as plotly holds them (x, y, visible, opacity, meta)."""
    return page.evaluate(f"""() => {{ {DECODE} return document.getElementById('{div}').data.map(t => ({{
        x: t.x === undefined ? dec(t.y).map((_, i) => (t.x0 || 0) + i * (t.dx === undefined ? 1 : t.dx))
                             : dec(t.x),
        y: dec(t.y), name: t.name || '',
        visible: t.visible === undefined ? true : t.visible,
        opacity: t.opacity === undefined ? 1 : t.opacity, meta: t.meta || null}})) }}""")


def shown(traces):
    return [t for t in traces if t["visible"] is True and t["opacity"] > 0]


def in_view(page, locator, tries=60):
    """Scroll ``locator`` to the middle of the window (not under the sticky header) and return
    its box once it lies inside the window and has stopped moving: the page above it may still
    be laying out (MathJax, other figures), which moves it after the scroll."""
    last = None
    for _ in range(tries):
        locator.evaluate("e => e.scrollIntoView({block: 'center'})")
        page.wait_for_timeout(150)
        box = locator.bounding_box()
        height = page.viewport_size["height"]
        inside = box and box["y"] >= 0 and box["y"] + box["height"] <= height
        if inside and last is not None and abs(box["y"] - last["y"]) < 0.5:
            return box
        last = box if inside else None
    raise AssertionError(f"the control never settled inside the window (last box {box})")


def move_slider(page, div, index, fraction):
    """Click slider ``index`` of the figure at ``fraction`` of its rail (plotly picks the step)."""
    rail = page.locator(f"#{div} .slider-rail-touch-rect").nth(index)
    box = in_view(page, rail)
    page.mouse.click(box["x"] + fraction * box["width"], box["y"] + box["height"] / 2)
    page.wait_for_timeout(300)


def _entry_seen(button):
    """Whether a reader sees ``button`` of an open drop-down (the point at its centre is
    the button's, not the header's or the list's clipped-off part)."""
    return button.evaluate("""b => { const r = b.getBoundingClientRect();
        const e = document.elementFromPoint(r.x + r.width / 2, r.y + r.height / 2);
        return r.height > 0 && b.contains(e); }""")


def choose(page, div, entry, menu=0):
    """Open drop-down ``menu`` of the figure and click its entry number ``entry`` (``None``:
    the first entry in view that is not the active one) as a reader does, and return the
    number clicked. plotly scrolls a long list to its active entry when it opens: the
    entries above it lie clipped under the header, where a click closes the menu instead
    (a reader scrolls the list first). Fails unless the entry is in view and plotly took
    the click (its ``plotly_buttonclicked`` event names the entry)."""
    page.evaluate(f"""() => {{ const gd = document.getElementById('{div}');
        gd.__clicked = null;
        if (!gd.__listening) {{ gd.on('plotly_buttonclicked', e => {{ gd.__clicked = e.active; }});
                                gd.__listening = true; }} }}""")
    # plotly listens for the click on its SVG groups; the event goes to them directly
    header = page.locator(f"#{div} .updatemenu-header-group").nth(menu)
    box = in_view(page, header)
    page.mouse.click(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    page.wait_for_timeout(300)
    buttons = page.locator(f"#{div} .updatemenu-dropdown-button-group .updatemenu-dropdown-button")
    active = page.evaluate(f"() => document.getElementById('{div}')._fullLayout.updatemenus[{menu}].active")
    seen = [k for k in range(buttons.count()) if _entry_seen(buttons.nth(k))]
    if entry is None:
        entry = next(k for k in seen if k != active)
    assert entry in seen, f"entry {entry} of the drop-down of #{div} is not in view (in view: {seen})"
    box = buttons.nth(entry).bounding_box()
    page.mouse.click(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    page.wait_for_timeout(300)
    clicked = page.evaluate(f"() => document.getElementById('{div}').__clicked")
    assert clicked == entry, f"the click on entry {entry} of #{div} did not register ({clicked})"
    return entry


def pixels(page, div):
    return page.locator(f"#{div}").screenshot()


def _moves(page, div, act):
    before = pixels(page, div)
    act()
    page.wait_for_timeout(300)
    return pixels(page, div) != before


CONTROLS = {
    "baumgarte": [lambda pg, d: move_slider(pg, d, 0, 0.05), lambda pg, d: move_slider(pg, d, 1, 0.3)],
    "scenarios": [lambda pg, d: move_slider(pg, d, 0, 0.98), lambda pg, d: choose(pg, d, 3)],
    "stability": [lambda pg, d: move_slider(pg, d, 0, 0.1)],
    "modes-bicycle": [lambda pg, d: choose(pg, d, None)],
    "modes-scooter": [lambda pg, d: choose(pg, d, None)],
    "control": [lambda pg, d: move_slider(pg, d, 0, 0.0), lambda pg, d: move_slider(pg, d, 1, 1.0)],
}


@pytest.mark.parametrize("key", list(EXPLORERS))
def test_explorer_moves_offline(browser, site, key):
    """Each control of the explorer changes the drawn figure; nothing outside the site is asked
    for, nothing goes wrong in the console; the figure fits its column, its labels whole and
    apart, at 1280 px (light) and 390 px (dark, where it is restyled)."""
    page_name, div = EXPLORERS[key]
    page, problems, blocked = open_explorer(browser, site, key)
    text = page.locator(f"#{div}-box .scooter-explorer-note").inner_text()
    assert "precomputed" in text.lower() and "nothing is computed in your browser" in text.lower()
    for k, act in enumerate(CONTROLS[key]):
        assert _moves(page, div, lambda: act(page, div)), f"control {k} of {key} changed nothing"
    assert not problems, problems
    assert not blocked, f"requests outside the site: {blocked}"
    assert page.evaluate("() => window.__plotly_at_dcl") == "undefined", \
        "the page waited for plotly.js before its content was ready"
    _check_view(page, key, 1280, False)
    # the other end of the screens (a phone) and the other theme: one more opening, not all four
    page, problems, blocked = open_explorer(browser, site, key, 390, True)
    _check_view(page, key, 390, True)
    assert not problems and not blocked, (problems, blocked)
    if SCREENSHOTS:
        (SHOTS / f"{key}-load-seconds.json").write_text(json.dumps(
            {f"{w}{'-dark' if d else ''}": s for (k, w, d), s in _TIMES.items() if k == key}))


#: JavaScript: what is wrong with the labels of the figure in ``div``, from the boxes the
#: browser drew them in (any font): titles, axis titles, tick labels, slider and legend texts
#: that overlap one another (tick labels of one axis excepted), a text beyond the figure's
#: width, a name of a scatter point (a root) not wholly inside its plot.
LABELS = """(div) => {
  const gd = document.getElementById(div), box = (e) => e.getBoundingClientRect();
  const kinds = {title: '.annotation-text', axis: '[class^="g-x"] text, [class^="g-y"] text',
                 slider: '.slider-group .slider-label', legend: '.legend .legendtext',
                 menu: '.updatemenu-header-group text', tick: '.xtick text, .ytick text'};
  const items = [], out = [], svg = box(gd.querySelector('.main-svg'));
  for (const [kind, sel] of Object.entries(kinds))
    gd.querySelectorAll(sel).forEach(e => { const r = box(e);
      if (r.width > 0 && e.textContent.trim()) items.push({kind, text: e.textContent.trim(), r}); });
  for (const a of items)
    if (a.r.left < svg.left - 1 || a.r.right > svg.right + 1) out.push(`${a.kind} "${a.text}" sticks out`);
  for (let i = 0; i < items.length; i++) for (let j = i + 1; j < items.length; j++) {
    const a = items[i], b = items[j];
    if (a.kind === 'tick' && b.kind === 'tick') continue;
    const w = Math.min(a.r.right, b.r.right) - Math.max(a.r.left, b.r.left);
    const h = Math.min(a.r.bottom, b.r.bottom) - Math.max(a.r.top, b.r.top);
    if (w > 1 && h > 1) out.push(`${a.kind} "${a.text}" overlaps ${b.kind} "${b.text}"`);
  }
  const plots = [...gd.querySelectorAll('.nsewdrag')].map(box);
  gd.querySelectorAll('.scatterlayer .textpoint text').forEach(t => {
    if (!t.textContent.trim()) return;
    const r = box(t), x = (r.left + r.right) / 2, y = (r.top + r.bottom) / 2;
    const p = plots.find(d => x >= d.left && x <= d.right && y >= d.top && y <= d.bottom);
    if (!p || r.left < p.left - 1 || r.right > p.right + 1 || r.top < p.top - 1 || r.bottom > p.bottom + 1)
      out.push(`the name "${t.textContent}" is cut by its plot's edge`);
  });
  return out;
}"""


def label_problems(page, div):
    """What :data:`LABELS` finds, and for the root locus at every speed of its slider."""
    found = page.evaluate(LABELS, div)
    if div == EXPLORERS["stability"][1]:
        n = page.evaluate(f"() => document.getElementById('{div}').layout.sliders[0].steps.length")
        for k in range(n):  # what the slider's step does, step by step
            page.evaluate(f"""async () => {{ const gd = document.getElementById('{div}');
                const step = gd.layout.sliders[0].steps[{k}];
                await Plotly[step.method](gd, ...step.args); }}""")
            found += [f"step {k}: {p}" for p in page.evaluate(LABELS, div)]
    return found


def _check_view(page, key, width, dark):
    """The figure fits its column at ``width``, its labels are whole and apart; in dark mode
    it is restyled; the screenshot (``SCOOTER_SCREENSHOTS=1``). Closes the page."""
    div = EXPLORERS[key][1]
    labels = label_problems(page, div)
    # the figure fits the page's column (the page's own equations may not, at 390 px)
    overflow = page.evaluate(f"""() => {{
        const box = document.getElementById('{div}-box').parentElement.getBoundingClientRect();
        const svg = document.querySelector('#{div} .main-svg').getBoundingClientRect();
        return Math.max(svg.right - box.right, box.left - svg.left, svg.right - innerWidth);
    }}""")
    if dark:
        filt = page.evaluate(f"() => getComputedStyle(document.querySelector('#{div}')).filter")
        assert "invert" in filt, f"dark mode does not restyle the figure ({filt!r})"
    if SCREENSHOTS:
        SHOTS.mkdir(parents=True, exist_ok=True)
        page.locator(f"#{div}-box").screenshot(
            path=str(SHOTS / f"{key}-{width}{'-dark' if dark else ''}.png"))
    page.close()
    assert overflow <= 1, f"at {width} px the figure sticks out of its column by {overflow} px"
    assert not labels, f"at {width} px: {labels}"


def test_partial_bundles_are_the_shipped_plotly_js():
    """plotly's partial bundles in book/_ext are the published files (their SHA-256) of the
    plotly.js that the pinned plotly package ships (its licence header's version), and a page
    gets the smallest that draws its trace types."""
    import importlib
    import sys
    sys.path.insert(0, str(ROOT / "book" / "_ext"))
    try:
        po = importlib.import_module("plotly_offline")
    finally:
        sys.path.pop(0)
    po.check_bundles()  # raises with what to do
    assert po.js_version(po.plotly_source()) == po.BUNDLE_VERSION
    assert po.bundle_for({"scatter"}) == "plotly/plotly-basic.min.js"
    assert po.bundle_for({"scatter", "scatter3d"}) == "plotly/plotly-gl3d.min.js"
    assert po.bundle_for({"scatter", "heatmap"}) == po.PLOTLY_ENTRY
    body = ('<script type="application/json" class="scooter-explorer-figure" data-div="d">'
            '{"data": [{"type": "scatter"}], "frames": [{"data": [{"type": "scatter3d", '
            '"text": "<\\/b>"}]}]}</script>')
    assert po.trace_types(body) == {"scatter", "scatter3d"}


def test_explorer_pages_hold_figures_as_data(site):
    """No explorer page loads plotly.js from its head (the page would wait for 4.6 MB of
    script): each figure is a JSON block beside its empty div, drawn after the load event,
    with float32 coordinates (not float64), and the loader names a plotly.js that exists."""
    import re
    for page_name in sorted({p for p, _d in EXPLORERS.values()}):
        text = (site / f"{page_name}.html").read_text(encoding="utf-8")
        assert not re.search(r'<script[^>]*src="[^"]*plotly[^"]*"', text), page_name
        url = re.search(r's\.src = "([^"]*plotly[-a-z0-9]*\.min\.js)"', text)
        assert url and (site / page_name).parent.joinpath(url.group(1)).is_file(), page_name
        # plotly's partial bundles: none of the four pages needs the whole 4.8 MB library
        assert url.group(1).endswith(("plotly-basic.min.js", "plotly-gl3d.min.js")), url.group(1)
        for key, (p, div) in EXPLORERS.items():
            if p != page_name:
                continue
            block = re.search(r'<script type="application/json" class="scooter-explorer-figure" '
                              rf'data-div="{div}"[^>]*>(.*?)</script>', text, re.S)
            assert block, f"{key}: no figure data for #{div}"
            fig = json.loads(block.group(1))
            assert fig["data"] and '"dtype":"f8"' not in block.group(1), key


def test_figures_are_drawn_when_the_reader_comes_near(browser, site):
    """Chapter 9 (three figures, two of them 3-D): once plotly.js has loaded, a figure more
    than a window's height below the view is not drawn (the page does not spend seconds on
    figures a reader may never reach); scrolled to, it is."""
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    page.set_default_timeout(180000)
    page.goto((site / "book/09_stability.html").as_uri(), wait_until="load")
    page.wait_for_function("() => window.Plotly !== undefined")
    page.wait_for_timeout(1000)
    far = page.evaluate("""() => [...document.querySelectorAll('.plotly-graph-div')]
        .filter(d => d.getBoundingClientRect().top > 2 * innerHeight)
        .map(d => [d.id, d.hasAttribute('data-drawn')])""")
    assert far and not any(drawn for _id, drawn in far), far
    div = far[-1][0]
    page.locator(f"#{div}").scroll_into_view_if_needed()
    page.wait_for_selector(f"#{div}[data-drawn] .main-svg", state="attached")
    page.close()


@pytest.mark.parametrize("key", ["modes-bicycle", "modes-scooter"])
def test_mode_shape_animation_plays(browser, site, key):
    """Choosing a mode in the menu (an entry a reader sees) plays its frames: the mode's
    frames differ, the vehicle drawn moves (plotly's data changes, and so do the pixels of
    the 3-D scene a reader looks at), with nothing asked of outside the site and a quiet
    console."""
    _page_name, div = EXPLORERS[key]
    page, problems, blocked = open_explorer(browser, site, key)
    entry = choose(page, div, None)
    frames = page.evaluate(f"""() => {{ {DECODE} return document.getElementById('{div}')
        ._transitionData._frames.filter(f => f.name.startsWith('m{entry}-'))
        .map(f => f.data.map(t => [dec(t.x), dec(t.y), dec(t.z)])) }}""")
    assert len(frames) >= 16, f"mode {entry} has {len(frames)} frames"
    # a real root's shape goes as sin(theta): 16 phases give 9 different poses
    assert len({json.dumps(f) for f in frames}) >= 8, "the mode's frames are (nearly) all the same"
    seen, shots = set(), set()
    for _ in range(60):  # 70 ms a frame; a loaded machine draws 3-D slowly: look for up to 9 s+
        if not page.evaluate(f"() => !!document.getElementById('{div}')._transitionData._animationRaf"):
            choose(page, div, entry)  # played to its end while the pixels were read: again
        seen.add(json.dumps(page.evaluate(f"""() => {{ {DECODE} return document.getElementById('{div}')
            .data.slice(0, 4).map(t => [dec(t.x), dec(t.y), dec(t.z)]) }}""")))
        shots.add(pixels(page, div))
        if len(seen) >= 3 and len(shots) >= 3:
            break
        page.wait_for_timeout(150)
    assert len(seen) >= 3, "the animation does not play (the frame drawn does not change)"
    assert len(shots) >= 3, "the 3-D scene's pixels do not change while the animation plays"
    assert not problems and not blocked, (problems, blocked)
    page.close()


# -- the numbers drawn are the package's ----------------------------------------------------
def _by_grid(traces, grid, **meta):
    out = [t for t in traces if t["meta"] and t["meta"].get("grid") == grid
           and all(t["meta"].get(k) == v for k, v in meta.items())]
    assert out, f"no trace for the grid point {grid} {meta}"
    return out


def test_baumgarte_numbers_are_a_fresh_run(browser, site):
    from scooter.analysis.simulate import simulate
    from scooter.faces.explorers import BAUMGARTE_GRID
    page, _p, _b = open_explorer(browser, site, "baumgarte")
    traces = figure_data(page, EXPLORERS["baumgarte"][1])
    page.close()
    a, b = RNG.choice(BAUMGARTE_GRID["alpha"]), RNG.choice(BAUMGARTE_GRID["beta"])
    what = f"alpha = {a}, beta = {b}"
    run = simulate("constant-speed", t_end=BAUMGARTE_GRID["t_end"], alpha=a, beta=b, progress=False)
    decay, hol, non = sorted(_by_grid(traces, [a, b]), key=lambda t: t["meta"]["panel"])
    np.testing.assert_allclose(decay["y"], baumgarte_decay(a, b, np.array(decay["x"])),
                               rtol=RTOL, atol=1e-12, err_msg=what)
    floor = 1e-18
    for tr, cols in ((hol, slice(0, 8)), (non, slice(8, None))):
        np.testing.assert_allclose(tr["x"], run.t, rtol=RTOL, atol=1e-12)
        fresh = np.abs(run.residual[:, cols]).max(axis=1)
        page_values = np.array(tr["y"]) - floor
        # residuals at the rounding level (under 1e-13) are noise: both must be small there
        small = fresh < 1e-13
        assert np.all(page_values[small] < 1e-12), what
        np.testing.assert_allclose(page_values[~small], fresh[~small], rtol=RTOL, err_msg=what)


def test_scenario_numbers_are_a_fresh_run(browser, site):
    from scooter.analysis.simulate import simulate
    from scooter.faces.explorers import SCENARIO_EVERY, SCENARIO_GRID
    page, _p, _b = open_explorer(browser, site, "scenarios")
    traces = figure_data(page, EXPLORERS["scenarios"][1])
    page.close()
    name = RNG.choice(list(SCENARIO_GRID))
    setting, _label, _unit, values, extra = SCENARIO_GRID[name]
    v = RNG.choice(values)
    what = f"{name}, {setting} = {v}"
    run = simulate(name, progress=False, **{setting: v}, **extra)
    N = run.normal_forces
    fresh = {"speed": run["x2_d"], "pitch": run["theta2"], "roll": run["phi2"],
             "front": N[:, 0], "rear": N[:, 1]}
    for key, series in fresh.items():
        (tr,) = _by_grid(traces, [name, v], quantity=key)
        series = series[::SCENARIO_EVERY]
        np.testing.assert_allclose(tr["x"], run.t[::SCENARIO_EVERY], rtol=RTOL, atol=1e-12)
        scale = np.abs(series).max()
        np.testing.assert_allclose(tr["y"], series, rtol=RTOL, atol=1e-9 * scale,
                                   err_msg=f"{what}: {key}")
    falls = [t for t in traces if t["meta"] and t["meta"].get("grid") == [name, v]
             and t["meta"].get("quantity") == "fall"]
    assert bool(falls) == run.fell, what
    if run.fell:
        assert math.isclose(falls[0]["x"][0], run.t[::SCENARIO_EVERY][-1], rel_tol=RTOL)


def test_root_locus_numbers_are_a_fresh_linearisation(browser, site):
    from scooter.analysis.stability.linearisation import linearise
    from scooter.faces.explorers import STABILITY_SPEEDS
    page, _p, _b = open_explorer(browser, site, "stability")
    traces = figure_data(page, EXPLORERS["stability"][1])
    page.close()
    model = RNG.choice(["scooter", "benchmark-bicycle"])
    v = RNG.choice(STABILITY_SPEEDS)
    (tr,) = _by_grid(traces, [model, v])
    lin = linearise(model, v, progress=False, use_cache=False)    # fresh, not the cache's
    drawn = np.array(tr["x"]) + 1j * np.array(tr["y"])
    assert tr["meta"]["names"] == list(lin.modes), f"{model} at {v} m/s"
    scale = np.abs(lin.eigenvalues).max()
    np.testing.assert_allclose(drawn, lin.eigenvalues, rtol=RTOL, atol=1e-9 * scale,
                               err_msg=f"{model} at {v} m/s")


def test_control_numbers_are_a_fresh_design_and_run(browser, site):
    from scooter.analysis.simulate import simulate
    from scooter.faces import explorers as ex
    page, _p, _b = open_explorer(browser, site, "control")
    traces = figure_data(page, EXPLORERS["control"][1])
    page.close()
    k, v = RNG.choice(ex.CONTROL_GAINS), RNG.choice(ex.CONTROL_SPEEDS)
    what = f"k = {k}, v = {v}"
    (roots,) = _by_grid(traces, [k, v], quantity="roots")
    from scooter.analysis import result_cache
    with result_cache.disabled():                                 # fresh, not the cache's
        design = ex.control_module().roll_rate_design("scooter", [v], gain=k)
    drawn = np.sort_complex(np.array(roots["x"]) + 1j * np.array(roots["y"]))
    fresh = np.sort_complex(design.closed_loop[0])
    np.testing.assert_allclose(drawn, fresh, rtol=RTOL, atol=1e-9 * np.abs(fresh).max(),
                               err_msg=what)
    run = simulate("constant-speed", speed=v, controller="roll-rate", gain=k,
                   roll_rate=ex.KICK["roll_rate"], t_end=ex.KICK["t_end"], progress=False)
    for key, series in (("roll", run["phi2"]), ("torque", run.u[:, 7])):
        (tr,) = _by_grid(traces, [k, v], quantity=key)
        np.testing.assert_allclose(tr["y"], series, rtol=RTOL, atol=1e-9 * np.abs(series).max(),
                                   err_msg=f"{what}: {key}")
