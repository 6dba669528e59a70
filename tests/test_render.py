"""Tests for the episode pictures: RGB frames, GIF animations and trajectory/distance plots."""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pytest

from swarmtrack.env.config import make_config
from swarmtrack.env.render import (
    FrameRenderer,
    Trajectory,
    episode_distances,
    plot_episode,
    render_frame,
    save_episode,
    tracked_targets,
    view_bounds,
    write_gif,
)

CFG = make_config("3v3")  # 2000 m map, obs_range 200 m
STEPS = 20


def straight_history(cfg=CFG, steps: int = STEPS) -> list[dict]:
    """Targets flying straight out from the map centre; UAV i (i < m) starts 100 m below target i with
    the target's velocity plus 5 m/step downwards, so it drifts away from it at 5 m/step."""
    n, m = cfg.n_uavs, cfg.n_targets
    angle = 2 * np.pi * np.arange(m) / m + 0.3
    direction = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    t_start, t_vel = cfg.center + 300.0 * direction, 12.0 * direction
    u_start, u_vel = t_start[:n] - [0.0, 100.0], t_vel[:n] - [0.0, 5.0]
    return [{"uav_xy": u_start + k * u_vel, "uav_heading": np.arctan2(u_vel[:, 1], u_vel[:, 0]),
             "target_xy": t_start + k * t_vel, "target_heading": angle.copy(), "t": k}
            for k in range(steps + 1)]


def test_frame_shape_dtype_and_not_constant():
    frame = render_frame(CFG, straight_history())
    assert frame.shape == (480, 480, 3)
    assert frame.dtype == np.uint8
    assert frame.min() < frame.max()
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 20  # colours, not a flat image
    small = render_frame(CFG, straight_history(), size=200, view="auto")
    assert small.shape == (200, 200, 3)


def test_frame_is_a_fresh_array_each_call():
    a = render_frame(CFG, straight_history(steps=2))
    b = render_frame(CFG, straight_history(steps=12))
    assert not np.shares_memory(a, b)
    assert (a != b).any()


def _data_to_pixel(renderer: FrameRenderer, x: float, y: float) -> tuple[int, int]:
    """(row, col) in the frame of the data point (x, y) (Agg's origin is bottom-left)."""
    px, py = renderer.ax.transData.transform((x, y))
    return int(round(renderer.size - py)), int(round(px))


def test_uav_drawn_near_its_position():
    history = straight_history(steps=0)
    far = {**history[0], "uav_xy": history[0]["uav_xy"].copy()}
    far["uav_xy"][0] = [150.0, 1850.0]  # UAV 0 parked in a corner, away from everything else
    near = {**far, "uav_xy": far["uav_xy"].copy()}
    near["uav_xy"][0] = [1500.0, 300.0]  # ... then moved to an empty region
    renderer = FrameRenderer(CFG, size=400)
    bounds = view_bounds(CFG, [far], "map")
    img_far = renderer.draw(Trajectory.from_history(CFG, [far]), 0, bounds)
    img_near = renderer.draw(Trajectory.from_history(CFG, [near]), 0, bounds)
    diff = (img_far.astype(int) - img_near.astype(int)).any(axis=2)
    rows, cols = np.nonzero(diff)
    assert rows.size > 0
    row, col = _data_to_pixel(renderer, 1500.0, 300.0)
    # the changed pixels cluster around the new position (and the old one), within the sensing circle
    radius_px = CFG.obs_range / (bounds[1] - bounds[0]) * renderer.ax.bbox.width
    near_new = (np.hypot(rows - row, cols - col) <= radius_px + 3)
    old_row, old_col = _data_to_pixel(renderer, 150.0, 1850.0)
    near_old = (np.hypot(rows - old_row, cols - old_col) <= radius_px + 3)
    assert near_new.sum() > 100
    assert (near_new | near_old).all()
    # the marker itself: strongly changed pixels right at the new position
    box = diff[row - 4: row + 5, col - 4: col + 5]
    assert box.mean() > 0.5


def test_tracked_target_is_highlighted():
    cfg = make_config("3v3", n_uavs=1, n_targets=1)
    snap = {"uav_xy": np.array([[1000.0, 1000.0]]), "uav_heading": np.zeros(1),
            "target_xy": np.array([[1100.0, 1000.0]]), "target_heading": np.zeros(1), "t": 0}
    away = {**snap, "target_xy": np.array([[1100.0, 1600.0]])}
    assert tracked_targets(cfg, snap["uav_xy"], snap["target_xy"]).all()
    assert not tracked_targets(cfg, away["uav_xy"], away["target_xy"]).any()
    red = np.array([214, 39, 40])

    def reddish(img: np.ndarray) -> int:
        return int((np.abs(img.astype(int) - red).sum(axis=2) < 60).sum())

    assert reddish(render_frame(cfg, [snap])) > 10
    assert reddish(render_frame(cfg, [away])) == 0


def test_view_bounds():
    history = straight_history()
    assert view_bounds(CFG, history, "map")[0] < 0 < CFG.map_size < view_bounds(CFG, history, "map")[1]
    x0, x1, y0, y1 = view_bounds(CFG, history, "auto")
    assert x1 - x0 == pytest.approx(y1 - y0)  # square
    assert x1 - x0 < CFG.map_size  # zoomed in
    pts = np.concatenate([np.concatenate([s["uav_xy"], s["target_xy"]]) for s in history])
    assert (pts[:, 0] - CFG.obs_range >= x0 - 1e-9).all() and (pts[:, 0] + CFG.obs_range <= x1 + 1e-9).all()
    assert (pts[:, 1] - CFG.obs_range >= y0 - 1e-9).all() and (pts[:, 1] + CFG.obs_range <= y1 + 1e-9).all()
    corner = [{**history[0], "uav_xy": np.array([[5.0, 5.0]] * 3)}]
    cx0, _, cy0, _ = view_bounds(CFG, corner, "auto")
    assert cx0 >= -0.02 * CFG.map_size - 1e-9 and cy0 >= -0.02 * CFG.map_size - 1e-9  # clipped to the map
    with pytest.raises(ValueError, match="view"):
        view_bounds(CFG, history, "zoom")


def test_episode_distances():
    history = straight_history(steps=10)
    to_target, to_uav = episode_distances(CFG, history)
    assert to_target.shape == to_uav.shape == (11, 3)
    # UAV i starts 100 m below target i and drifts 5 m/step further away
    np.testing.assert_allclose(to_target[:, 0], 100 + 5 * np.arange(11))
    u = history[4]["uav_xy"]
    np.testing.assert_allclose(to_uav[4, 0], min(np.linalg.norm(u[0] - u[1]), np.linalg.norm(u[0] - u[2])))
    single = make_config("3v3", n_uavs=1)
    _, none = episode_distances(single, [{**h, "uav_xy": h["uav_xy"][:1], "uav_heading": h["uav_heading"][:1]}
                                         for h in history])
    assert none is None


def test_png_written_and_readable(tmp_path):
    out = tmp_path / "episode.png"
    assert plot_episode(CFG, straight_history(), out, title="test") == out
    img = iio.imread(out)
    assert img.ndim == 3 and img.shape[0] > 300 and img.shape[1] > 600
    assert img[..., :3].min() < img[..., :3].max()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["episode.png"]


def test_png_single_uav(tmp_path):
    cfg = make_config("3v3", n_uavs=1)
    history = [{**h, "uav_xy": h["uav_xy"][:1], "uav_heading": h["uav_heading"][:1]}
               for h in straight_history()]
    save_episode(cfg, history, tmp_path / "one.png")
    assert iio.imread(tmp_path / "one.png").ndim == 3


def test_gif_one_frame_per_snapshot(tmp_path):
    history = straight_history(steps=12)
    out = tmp_path / "episode.gif"
    write_gif(CFG, history, out, fps=5, size=160, frame_step=1, colors=256, legend=False)
    frames = iio.imread(out, index=None)
    assert frames.shape[:3] == (13, 160, 160)
    assert iio.immeta(out).get("loop") == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["episode.gif"]
    # the shared palette keeps the frames close to what render_frame draws
    last = render_frame(CFG, history, size=160, view=view_bounds(CFG, history, "auto"))
    assert np.abs(frames[-1][..., :3].astype(int) - last.astype(int)).mean() < 4
    assert (frames[0] != frames[-1]).any()


def test_gif_defaults_skip_frames_keep_the_last_and_add_title_legend_and_scale(tmp_path):
    history = straight_history(steps=12)
    plain, dressed = tmp_path / "plain.gif", tmp_path / "dressed.gif"
    write_gif(CFG, history, plain, size=160, frame_step=1, colors=256, legend=False)
    write_gif(CFG, history, dressed, size=160, title="a title")
    frames = iio.imread(dressed, index=None)
    assert len(frames) == 7  # snapshots 0, 2, ..., 12: every second one, and the last
    assert len(np.unique(frames.reshape(-1, frames.shape[-1]), axis=0)) <= 64
    top = slice(0, 5)  # the title's band: one colour (the background) without a title

    def colours(img):
        return len(np.unique(img[top][..., :3].reshape(-1, 3), axis=0))

    assert colours(iio.imread(plain, index=0)) == 1 and colours(frames[0]) > 1
    assert dressed.stat().st_size < plain.stat().st_size


def test_nice_scale_lengths():
    from swarmtrack.env.render import nice_length

    assert [nice_length(x) for x in (3.0, 199.0, 200.0, 450.0, 999.0, 2400.0)] == [2, 100, 200, 200, 500, 2000]


def test_target_trackers_name_the_nearest_uav_in_range():
    from swarmtrack.env.render import target_trackers

    cfg = make_config("3v3", n_uavs=2, n_targets=1)
    snap = {"uav_xy": np.array([[0.0, 0.0], [150.0, 0.0]]), "uav_heading": np.zeros(2),
            "target_xy": np.array([[100.0, 0.0]]), "target_heading": np.zeros(1), "t": 0}
    far = {**snap, "target_xy": np.array([[900.0, 900.0]]), "t": 1}
    assert target_trackers(cfg, [snap, far]).tolist() == [[1], [-1]]


def test_save_episode_dispatch_and_overwrite(tmp_path):
    history = straight_history(steps=5)
    save_episode(CFG, history, tmp_path / "a.gif", size=96)
    save_episode(CFG, history, tmp_path / "a.gif", size=96)  # replaces the old file
    save_episode(CFG, history, str(tmp_path / "b.PNG"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.gif", "b.PNG"]
    assert iio.imread(tmp_path / "a.gif", index=None).shape[0] == 4  # snapshots 0, 2, 4 and the last, 5


@pytest.mark.parametrize("name", ["episode.mp4", "episode", "episode.png.txt"])
def test_bad_suffix_raises(tmp_path, name):
    with pytest.raises(ValueError, match=r"must end in \.png or \.gif"):
        save_episode(CFG, straight_history(steps=2), tmp_path / name)
    assert list(tmp_path.iterdir()) == []


def test_failed_write_leaves_nothing(tmp_path):
    with pytest.raises(ValueError, match="fps"):
        write_gif(CFG, straight_history(steps=2), tmp_path / "x.gif", fps=0)
    with pytest.raises(ValueError, match="uav_xy"):
        plot_episode(CFG, [{**straight_history(steps=0)[0], "uav_xy": np.zeros((2, 2))}], tmp_path / "x.png")
    with pytest.raises(ValueError, match="empty"):
        write_gif(CFG, [], tmp_path / "x.gif")
    assert list(tmp_path.iterdir()) == []


def test_interrupted_write_keeps_old_file_and_no_temp(tmp_path, monkeypatch):
    from swarmtrack.env import render

    out = tmp_path / "episode.png"
    out.write_bytes(b"old")

    def broken_savefig(self, fname, **kwargs):
        with open(fname, "wb") as f:
            f.write(b"partial")
        raise OSError("disk full")

    monkeypatch.setattr(render.Figure, "savefig", broken_savefig)
    with pytest.raises(OSError, match="disk full"):
        plot_episode(CFG, straight_history(steps=2), out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["episode.png"]
    assert out.read_bytes() == b"old"


def test_frames_reuse_one_figure_and_one_full_draw(tmp_path, monkeypatch):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from swarmtrack.env import render

    assert render._cached_renderer(CFG, 480) is render._cached_renderer(CFG, 480)
    full_draws = []
    original = FigureCanvasAgg.draw

    def counting_draw(self):
        full_draws.append(self)
        return original(self)

    monkeypatch.setattr(FigureCanvasAgg, "draw", counting_draw)
    write_gif(CFG, straight_history(steps=30), tmp_path / "x.gif", size=120)
    assert len(full_draws) == 1  # the static background once; each frame only blits the moving artists
