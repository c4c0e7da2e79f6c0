"""The 3-D animation: frames resampled at fps, a playable HTML player, a GIF, the CLI."""
import re

import numpy as np
import pytest

from scooter.faces import animation
from scooter.faces.cli import main


@pytest.fixture(scope="module")
def result():
    from scooter.analysis.simulate import simulate
    return simulate("motor", t_end=0.5, progress=False)


def test_frame_indices_resample_at_fps():
    t = np.arange(0.0, 10.0 + 1e-9, 0.01)
    idx = animation.frame_indices(t, fps=12)
    assert len(idx) == 121                          # 10 s at 12 fps, both ends
    np.testing.assert_allclose(t[idx[:-1]], np.arange(120) / 12, atol=0.005)
    assert idx[-1] == len(t) - 1
    slow = animation.frame_indices(t[:101], fps=10, playback=0.5)   # 1 s in slow motion
    assert len(slow) == 21
    fell = np.append(np.arange(0.0, 1.0, 0.01), 0.9937)           # a run that stops at the fall
    assert animation.frame_indices(fell, fps=10)[-1] == len(fell) - 1
    with pytest.raises(ValueError, match="fps"):
        animation.frame_indices(t, fps=0)


def test_scene_draws_the_mechanism(result):
    scene = animation.ScooterScene(result)
    k = len(result.t) - 1
    scene.draw(k)
    p = result.params
    r5, A5 = result.r[k, 3], result.rotations[k, 3]
    # the front tread circle lies in the wheel's x-z plane at radius R + e around its centre
    x, y, z = scene.wheels["5"]["tread"].get_data_3d()
    pts = np.stack([x, y, z], axis=1) - r5
    np.testing.assert_allclose(np.linalg.norm(pts, axis=1), p.RF + p.eF, rtol=1e-12)
    np.testing.assert_allclose(pts @ A5[:, 1], 0.0, atol=1e-12)
    # the mark turns with the wheel: it points along the wheel's x axis
    x, y, z = scene.wheels["5"]["mark"].get_data_3d()
    np.testing.assert_allclose([x[1] - x[0], y[1] - y[0], z[1] - z[0]], (p.RF + p.eF) * A5[:, 0])
    # the camera follows the deck; the time stamp says where we are
    lo, hi = scene.ax.get_xlim()
    assert (lo + hi) / 2 == pytest.approx(result.q[k, 0])
    assert f"t = {result.t[k]:5.2f} s" in scene.stamp.get_text()
    # contacts and ground tracks come from result.contact
    x, y, z = scene.track_f.get_data_3d()
    np.testing.assert_array_equal(x, result.contact[:, 0, 0])
    x, y, z = scene.rider_cg.get_data_3d()
    np.testing.assert_allclose([x[0], y[0], z[0]], result.r[k, 6])


def test_html_player(result, tmp_path):
    n = len(animation.frame_indices(result.t, 12))
    path = animation.save(result, tmp_path / "scooter.html", fps=12)
    text = path.read_text()
    assert "new Animation(" in text and "<img id=" in text
    frames = set(re.findall(r"frames\[(\d+)\] = \"data:image/png;base64,", text))
    assert len(frames) == n
    assert "<script src" not in text                 # self-contained: nothing to download
    assert "font-awesome" not in text and not re.search(r'(href|src)="https?://', text)
    assert '<i class="fa ' not in text and "&#9654;" in text   # icons are plain symbols
    assert path.stat().st_size < 40_000 * n          # palette PNGs keep it small
    html = animation.to_html(result, fps=4)
    assert html._repr_html_() == str(html)


def test_gif_has_the_frame_count(result, tmp_path):
    from PIL import Image
    path = animation.save(result, tmp_path / "scooter.gif", fps=8)
    with Image.open(path) as img:
        assert img.n_frames == len(animation.frame_indices(result.t, 8))
    with pytest.raises(ValueError, match=r"\.html, \.gif or \.mp4"):
        animation.save(result, tmp_path / "scooter.avi")


def test_cli_animate(result, tmp_path, monkeypatch, capsys):
    import scooter.analysis.simulate
    seen = {}

    def fake(**kwargs):
        seen.update(kwargs)
        return result

    monkeypatch.setattr(scooter.analysis.simulate, "simulate", fake)
    out = tmp_path / "motor.gif"
    code = main(["animate", "motor", "--t-end", "0.5", "--torque-slope", "3", "--quiet",
                 "--output", str(out), "--fps", "6"])
    assert code == 0
    assert seen["torque_slope"] == 3.0 and seen["t_end"] == 0.5
    assert out.exists() and "frames at 6 fps" in capsys.readouterr().out
    assert main(["animate", "motor", "--output", str(tmp_path / "x.avi")]) == 2
    assert main(["animate", "motor", "--output", str(tmp_path / "x.gif"), "--fps", "0"]) == 2
    assert main(["animate", "flying", "--output", str(tmp_path / "x.gif")]) == 2
    err = capsys.readouterr().err
    assert "--output must name a .html, .gif or .mp4 file" in err and "unknown scenario" in err


def test_mp4_needs_ffmpeg(result, tmp_path, monkeypatch):
    monkeypatch.setattr(animation.shutil, "which", lambda name: None)
    with pytest.raises(ValueError, match="ffmpeg"):
        animation.save(result, tmp_path / "x.mp4")
    assert main(["animate", "motor", "--output", str(tmp_path / "x.mp4")]) == 2


def test_a_cached_player_is_a_fresh_one(result, tmp_path, monkeypatch):
    """The player comes from the cache only for the same run and options; it is the player a
    fresh drawing makes, with an element id of its own (two players on one page)."""
    import dataclasses
    monkeypatch.setenv("SCOOTER_CACHE_DIR", str(tmp_path / "cache"))
    short = dataclasses.replace(result, **{f: getattr(result, f)[:6] for f in
                                           ("t", "q", "qd", "lam", "residual", "energy", "r",
                                            "contact", "rotations", "u")})
    miss = animation.to_html(short, fps=8, dpi=40)
    hit = animation.to_html(short, fps=8, dpi=40)
    fresh = animation.to_html(short, fps=8, dpi=40, use_cache=False)
    ids = [animation._PLAYER_ID.search(h).group(1) for h in (miss, hit, fresh)]
    assert len(set(ids)) == 3
    assert miss.replace(ids[0], "ID") == hit.replace(ids[1], "ID") == fresh.replace(ids[2], "ID")
    assert len(list((tmp_path / "cache").glob("animation-*.json"))) == 1
    moved = dataclasses.replace(short, q=short.q + 1e-3)       # another run: another player
    assert animation._player_key(moved, {}) != animation._player_key(short, {})
    animation.to_html(short, fps=8, dpi=41)                    # other options: another one
    assert len(list((tmp_path / "cache").glob("animation-*.json"))) == 2


def test_the_player_key_names_a_controller_by_its_content(result):
    """A controlled run's scenario holds a controller object: two equal ones give one key (its
    repr, with its address, would give a new key in every process), another gain another key,
    and an object without a description no key (the player is drawn afresh)."""
    import dataclasses

    from scooter.models.control_law import Controller

    class Gain(Controller):
        def __init__(self, k):
            self.k = k

        def describe(self):
            return {"kind": "gain", "k": self.k}

        def compiled(self):
            return np.array([1.0, self.k])

    def run_with(controller):
        return dataclasses.replace(result, scenario=dataclasses.replace(result.scenario,
                                                                        controller=controller))

    key = animation._player_key(run_with(Gain(2.0)), {"fps": 8})
    assert key is not None and key == animation._player_key(run_with(Gain(2.0)), {"fps": 8})
    assert animation._player_key(run_with(Gain(3.0)), {"fps": 8}) != key
    assert animation._player_key(run_with(object()), {"fps": 8}) is None
