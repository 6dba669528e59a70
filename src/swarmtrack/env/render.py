"""Pictures of tracking episodes: RGB frames, GIF animations and paper-style trajectory plots.

An episode's *history* is a list of snapshot dicts, one per time step starting with the reset state,
each with ``uav_xy`` (n, 2), ``uav_heading`` (n,), ``target_xy`` (m, 2), ``target_heading`` (m,) and
``t`` (the dicts ``TrackingParallelEnv.snapshot`` returns).

* :func:`render_frame` draws the last state of a history as an ``(size, size, 3)`` uint8 image;
  :class:`FrameRenderer` keeps one figure and its artists alive so that many frames are cheap.
* :func:`write_gif` animates a whole history, one frame per snapshot.
* :func:`plot_episode` draws a PNG in the style of the paper's figures 4 and 8: x-y trajectories next to
  the UAV-target and UAV-UAV distances over time.
* :func:`save_episode` picks between the two by the path's suffix.

Everything uses matplotlib's Agg canvas directly (no pyplot, no GUI backend), so it works headless
and in threads that do not own a display. Files are written atomically (temp file + ``os.replace``).
"""

from __future__ import annotations

import functools
import os
import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import imageio.v3 as iio
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.markers import MarkerStyle
from matplotlib.patches import Circle, Rectangle
from matplotlib.path import Path as MplPath
from matplotlib.ticker import MaxNLocator
from matplotlib.transforms import Affine2D
from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar
from PIL import Image

from ..errors import SwarmtrackError
from ..io import atomic_write_with
from ..tables import counted
from .config import EnvConfig

Bounds = tuple[float, float, float, float]
"""(x_min, x_max, y_min, y_max) of a view, in metres."""
View = str | Bounds
"""``"map"`` (the whole map), ``"auto"`` (the region the episode used) or explicit bounds."""

# UAV colours: tab10 without its red (kept for tracked targets and danger lines) and its grey.
_UAV_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf",
               "#393b79", "#637939", "#8c6d31", "#7b4173", "#3182bd", "#31a354", "#756bb1", "#e6550d")
_TARGET_COLOR = "#222222"
_TRACKED_COLOR = "#d62728"
_HALO_COLOR = "#ffbf00"
_OUTSIDE_FACE = "#e4e4e4"
_FRAME_INCHES = 4.8  # frames are laid out at this size; dpi = size / _FRAME_INCHES

# An arrowhead pointing along +x: the heading-oriented UAV marker.
_ARROW = MplPath([(1.0, 0.0), (-0.7, 0.6), (-0.35, 0.0), (-0.7, -0.6), (1.0, 0.0)],
                 [MplPath.MOVETO, MplPath.LINETO, MplPath.LINETO, MplPath.LINETO, MplPath.CLOSEPOLY])


def uav_color(i: int) -> str:
    """The colour of UAV ``i`` (the same in frames, GIFs and plots)."""
    return _UAV_COLORS[i % len(_UAV_COLORS)]


def _heading_marker(heading: float) -> MarkerStyle:
    return MarkerStyle(_ARROW, transform=Affine2D().rotate(float(heading)))


@dataclass(frozen=True)
class Trajectory:
    """A history stacked into arrays: T snapshots of n UAVs and m targets."""

    uav_xy: np.ndarray  # (T, n, 2)
    uav_heading: np.ndarray  # (T, n)
    target_xy: np.ndarray  # (T, m, 2)
    target_heading: np.ndarray  # (T, m)
    t: np.ndarray  # (T,) int

    @classmethod
    def from_history(cls, cfg: EnvConfig, history: Sequence[Mapping[str, Any]] | Trajectory) -> Trajectory:
        """Stack and check a list of snapshots (a Trajectory passes through unchanged)."""
        if isinstance(history, Trajectory):
            return history
        if len(history) == 0:
            raise SwarmtrackError("history is empty: it needs at least the reset snapshot")
        n, m = cfg.n_uavs, cfg.n_targets
        shapes = {"uav_xy": (n, 2), "uav_heading": (n,), "target_xy": (m, 2), "target_heading": (m,)}
        arrays = {}
        for key, shape in shapes.items():
            try:
                arr = np.stack([np.asarray(snap[key], dtype=np.float64) for snap in history])
            except KeyError:
                raise SwarmtrackError(f"every snapshot needs the key {key!r}") from None
            except ValueError as err:  # ragged shapes
                raise SwarmtrackError(f"snapshots disagree on the shape of {key!r}: {err}") from None
            if arr.shape[1:] != shape:
                raise SwarmtrackError(f"{key} must have shape {shape} for this config, got {arr.shape[1:]}")
            arrays[key] = arr
        t = np.array([int(snap.get("t", k)) for k, snap in enumerate(history)])
        return cls(t=t, **arrays)

    def __len__(self) -> int:
        return len(self.t)


def _as_trajectory(cfg: EnvConfig, history: Sequence[Mapping[str, Any]] | Trajectory) -> Trajectory:
    return Trajectory.from_history(cfg, history)


def episode_distances(cfg: EnvConfig, history: Sequence[Mapping[str, Any]] | Trajectory
                      ) -> tuple[np.ndarray, np.ndarray | None]:
    """Per step and UAV: the distance to the nearest target (T, n) and to the nearest other UAV
    (T, n), the latter None when there is a single UAV."""
    traj = _as_trajectory(cfg, history)
    ut = np.linalg.norm(traj.uav_xy[:, :, None, :] - traj.target_xy[:, None, :, :], axis=-1)
    nearest_target = ut.min(axis=2)
    if cfg.n_uavs < 2:
        return nearest_target, None
    uu = np.linalg.norm(traj.uav_xy[:, :, None, :] - traj.uav_xy[:, None, :, :], axis=-1)
    idx = np.arange(cfg.n_uavs)
    uu[:, idx, idx] = np.inf
    return nearest_target, uu.min(axis=2)


def target_trackers(cfg: EnvConfig, history: Sequence[Mapping[str, Any]] | Trajectory) -> np.ndarray:
    """(T, m) int: at each step, the UAV nearest each target among those within sensing range, or -1."""
    traj = _as_trajectory(cfg, history)
    d = np.linalg.norm(traj.uav_xy[:, :, None, :] - traj.target_xy[:, None, :, :], axis=-1)  # (T, n, m)
    nearest = d.argmin(axis=1)
    return np.where(d.min(axis=1) <= cfg.obs_range, nearest, -1)


def tracked_targets(cfg: EnvConfig, uav_xy: np.ndarray, target_xy: np.ndarray) -> np.ndarray:
    """(m,) bool: which targets some UAV has within obs_range (the env's ``<=`` rule)."""
    d = np.linalg.norm(np.asarray(uav_xy)[:, None, :] - np.asarray(target_xy)[None, :, :], axis=-1)
    return (d <= cfg.obs_range).any(axis=0)


def view_bounds(cfg: EnvConfig, history: Sequence[Mapping[str, Any]] | Trajectory, view: View = "map"
                ) -> Bounds:
    """The square region a picture shows.

    ``"map"``: the whole map plus a thin border. ``"auto"``: the bounding box of every UAV and target
    position in the history, widened by obs_range, made square and moved/clipped into the map (plus
    the same border). A 4-tuple is used as given.
    """
    L = cfg.map_size
    pad = 0.02 * L
    if not isinstance(view, str):
        x0, x1, y0, y1 = (float(v) for v in view)
        if not (x1 > x0 and y1 > y0):
            raise SwarmtrackError(f"view bounds must be (x_min, x_max, y_min, y_max) with min < max, got {view!r}")
        return x0, x1, y0, y1
    if view == "map":
        return -pad, L + pad, -pad, L + pad
    if view != "auto":
        raise SwarmtrackError(f"view must be 'map', 'auto' or (x_min, x_max, y_min, y_max), got {view!r}")
    traj = _as_trajectory(cfg, history)
    pts = np.concatenate([traj.uav_xy.reshape(-1, 2), traj.target_xy.reshape(-1, 2)])
    lo = pts.min(axis=0) - cfg.obs_range
    hi = pts.max(axis=0) + cfg.obs_range
    side = float((hi - lo).max())
    if side >= L:
        return -pad, L + pad, -pad, L + pad
    center = (lo + hi) / 2
    lo = np.clip(center - side / 2, -pad, L + pad - side)
    return float(lo[0]), float(lo[0] + side), float(lo[1]), float(lo[1] + side)


class FrameRenderer:
    """One Agg figure with its artists, updated in place to draw frame after frame quickly."""

    def __init__(self, cfg: EnvConfig, size: int = 480, title: str | None = None, legend: bool = False):
        """``title`` (a line above the map) and ``legend`` (what the marks mean, and a scale bar) are
        drawn once, in the static background: the GIFs have them, the PettingZoo frames do not."""
        if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 32:
            raise SwarmtrackError(f"size must be an integer >= 32 pixels, got {size!r}")
        self.cfg = cfg
        self.size = int(size)
        self.legend = legend
        self.fig = Figure(figsize=(_FRAME_INCHES, _FRAME_INCHES), dpi=self.size / _FRAME_INCHES,
                          facecolor="white")
        self.canvas = FigureCanvasAgg(self.fig)
        ax = self.ax = self.fig.add_axes((0.1, 0.07, 0.87, 0.82 if title else 0.87))
        if title:
            self.fig.text(0.5, 0.985, title, ha="center", va="top", fontsize=8, wrap=True)
        ax.set_aspect("equal", adjustable="box")
        ax.tick_params(labelsize=6, length=2, pad=1.5)
        _map_axes(ax, cfg, linewidth=0.5)
        for spine in ax.spines.values():
            spine.set_linewidth(0.6)
        self.sense: list[Circle] = []
        self.uav_trail: list[Line2D] = []
        self.uav_marker: list[Line2D] = []
        for i in range(cfg.n_uavs):
            c = uav_color(i)
            circle = Circle((0, 0), cfg.obs_range, facecolor=c, alpha=0.10, edgecolor=c, linewidth=0.8,
                            zorder=1)
            ax.add_patch(circle)
            self.sense.append(circle)
            (trail,) = ax.plot([], [], "-", color=c, linewidth=1.2, alpha=0.85, zorder=2)
            (marker,) = ax.plot([], [], linestyle="none", marker=_heading_marker(0.0), markersize=11,
                                markerfacecolor=c, markeredgecolor="black", markeredgewidth=0.6, zorder=5)
            self.uav_trail.append(trail)
            self.uav_marker.append(marker)
        self.target_trail: list[Line2D] = []
        self.target_marker: list[Line2D] = []
        self.target_halo: list[Line2D] = []
        for _ in range(cfg.n_targets):
            (trail,) = ax.plot([], [], "--", color=_TARGET_COLOR, linewidth=0.9, alpha=0.7, zorder=2)
            (halo,) = ax.plot([], [], linestyle="none", marker="o", markersize=17, markerfacecolor="none",
                              markeredgecolor=_HALO_COLOR, markeredgewidth=2.2, zorder=3)
            (marker,) = ax.plot([], [], linestyle="none", marker="*", markersize=11,
                                markeredgecolor="black", markeredgewidth=0.6, zorder=4)
            self.target_trail.append(trail)
            self.target_halo.append(halo)
            self.target_marker.append(marker)
        self.text = ax.text(0.02, 0.98, "", transform=ax.transAxes, ha="left", va="top", fontsize=8,
                            family="monospace", zorder=10,
                            bbox={"boxstyle": "round,pad=0.25", "facecolor": "white", "alpha": 0.85,
                                  "edgecolor": "#999999", "linewidth": 0.5})
        # Everything that moves is "animated": the full draw skips it, draw() blits it over the background.
        dynamic = [*self.sense, *self.uav_trail, *self.target_trail, *self.target_halo, *self.target_marker,
                   *self.uav_marker, self.text]
        self._dynamic = sorted(dynamic, key=lambda a: a.get_zorder())
        for artist in self._dynamic:
            artist.set_animated(True)
        self._background: Any = None
        self._bounds: Bounds | None = None
        self._scale_bar: Any = None
        if legend:
            ax.legend(handles=_frame_legend_handles(cfg), loc="lower left", fontsize=5.5, framealpha=0.85,
                      handlelength=1.4, borderpad=0.4, labelspacing=0.3)

    def render(self, history: Sequence[Mapping[str, Any]] | Trajectory, view: View = "map") -> np.ndarray:
        """The last state of ``history`` with the trails that led to it."""
        traj = _as_trajectory(self.cfg, history)
        return self.draw(traj, len(traj) - 1, view_bounds(self.cfg, traj, view))

    def _add_scale_bar(self, bounds: Bounds) -> None:
        """A bar of a round length, about a fifth of the view's width, in the lower right corner."""
        if self._scale_bar is not None:
            self._scale_bar.remove()
        length = nice_length((bounds[1] - bounds[0]) / 5)
        label = f"{length / 1000:g} km" if length >= 1000 else f"{length:g} m"
        self._scale_bar = AnchoredSizeBar(self.ax.transData, length, label, "lower right", pad=0.4, sep=2,
                                          frameon=True, size_vertical=(bounds[3] - bounds[2]) / 150,
                                          fontproperties={"size": 6})
        self._scale_bar.patch.set_alpha(0.85)
        self.ax.add_artist(self._scale_bar)

    def draw(self, traj: Trajectory, k: int, bounds: Bounds) -> np.ndarray:
        """Frame ``k`` of a trajectory (trails over steps 0..k) inside ``bounds``: (size, size, 3) uint8."""
        cfg = self.cfg
        if self._background is None or bounds != self._bounds:
            # Draw the static part (axes, ticks, grid, map) once per view and keep its pixels.
            self.ax.set_xlim(bounds[0], bounds[1])
            self.ax.set_ylim(bounds[2], bounds[3])
            if self.legend:
                self._add_scale_bar(bounds)
            self.canvas.draw()
            self._background = self.canvas.copy_from_bbox(self.fig.bbox)
            self._bounds = bounds
        uxy, txy = traj.uav_xy[k], traj.target_xy[k]
        for i in range(cfg.n_uavs):
            self.sense[i].set_center((uxy[i, 0], uxy[i, 1]))
            self.uav_trail[i].set_data(traj.uav_xy[: k + 1, i, 0], traj.uav_xy[: k + 1, i, 1])
            self.uav_marker[i].set_data([uxy[i, 0]], [uxy[i, 1]])
            self.uav_marker[i].set_marker(_heading_marker(traj.uav_heading[k, i]))
        tracked = tracked_targets(cfg, uxy, txy)
        for j in range(cfg.n_targets):
            self.target_trail[j].set_data(traj.target_xy[: k + 1, j, 0], traj.target_xy[: k + 1, j, 1])
            self.target_marker[j].set_data([txy[j, 0]], [txy[j, 1]])
            self.target_marker[j].set_markerfacecolor(_TRACKED_COLOR if tracked[j] else "white")
            self.target_halo[j].set_data([txy[j, 0]], [txy[j, 1]])
            self.target_halo[j].set_visible(bool(tracked[j]))
        self.text.set_text(f"t = {int(traj.t[k])}/{cfg.episode_limit}  tracked {int(tracked.sum())}/"
                           f"{cfg.n_targets}")
        self.canvas.restore_region(self._background)
        for artist in self._dynamic:
            self.ax.draw_artist(artist)
        rgb = np.asarray(self.canvas.buffer_rgba())[..., :3]
        return _fit(rgb, self.size)


def nice_length(x: float) -> float:
    """The largest of 1, 2 or 5 times a power of ten that is at most ``x`` (``x`` > 0)."""
    power = 10.0 ** np.floor(np.log10(x))
    return float(max(m * power for m in (1, 2, 5) if m * power <= x))


def _frame_legend_handles(cfg: EnvConfig) -> list[Any]:
    return [Line2D([], [], linestyle="none", marker=_heading_marker(0.0), markersize=7, markerfacecolor="grey",
                   markeredgecolor="black", label="UAV (arrow: heading)"),
            Circle((0, 0), 1, facecolor="grey", alpha=0.2, edgecolor="grey", label=f"senses {cfg.obs_range:g} m"),
            Line2D([], [], linestyle="none", marker="*", markersize=7, markerfacecolor="white",
                   markeredgecolor="black", label="target, not tracked"),
            Line2D([], [], linestyle="none", marker="*", markersize=7, markerfacecolor=_TRACKED_COLOR,
                   markeredgecolor=_HALO_COLOR, label="target tracked")]


def _map_axes(ax: Any, cfg: EnvConfig, linewidth: float) -> None:
    """White map square with its border on a grey outside, grid above the map but below the data."""
    ax.set_aspect("equal", adjustable="box")
    ax.set_facecolor(_OUTSIDE_FACE)
    ax.set_axisbelow(True)  # grid at zorder 0.5
    ax.grid(True, color="#d9d9d9", linewidth=linewidth)
    L = cfg.map_size
    ax.add_patch(Rectangle((0, 0), L, L, facecolor="white", edgecolor="#333333", linewidth=1.2, zorder=0.2))


def _fit(img: np.ndarray, size: int) -> np.ndarray:
    """Crop or white-pad to exactly (size, size, 3) (guards against dpi rounding), as a fresh copy."""
    out = np.full((size, size, 3), 255, dtype=np.uint8)
    h, w = min(size, img.shape[0]), min(size, img.shape[1])
    out[:h, :w] = img[:h, :w]
    return out


@functools.lru_cache(maxsize=8)
def _cached_renderer(cfg: EnvConfig, size: int) -> FrameRenderer:
    return FrameRenderer(cfg, size)


def render_frame(cfg: EnvConfig, history: Sequence[Mapping[str, Any]] | Trajectory, size: int = 480,
                 view: View = "map") -> np.ndarray:
    """The current (last) state of ``history`` as an RGB ``(size, size, 3)`` uint8 image.

    UAVs are heading-oriented arrows with faint sensing circles (obs_range), targets are stars
    (red with a gold ring while some UAV is within obs_range), and every position so far leaves a trail.
    The figure is cached per (config, size), so successive calls only update data.
    """
    return _cached_renderer(cfg, size).render(history, view=view)


def _shared_palette(frames: np.ndarray, colors: int = 256) -> tuple[np.ndarray, bytes]:
    """Quantise (T, H, W, 3) frames to one palette of ``colors``: (T, H, W) indices and the RGB palette.

    One palette for the whole animation (taken from a few evenly spread frames) is several times
    faster to encode than a palette per frame, and avoids colour flicker.
    """
    picks = np.unique(np.linspace(0, len(frames) - 1, min(len(frames), 8)).astype(int))
    mosaic = Image.fromarray(np.ascontiguousarray(frames[picks].reshape(-1, *frames.shape[2:])))
    palette = mosaic.quantize(colors=colors, method=Image.Quantize.MEDIANCUT)
    indices = np.stack([np.asarray(Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE))
                        for f in frames])
    rgb = palette.getpalette() or []
    return indices, bytes(rgb[: 3 * colors])


def write_gif(cfg: EnvConfig, history: Sequence[Mapping[str, Any]] | Trajectory,
              path: str | os.PathLike[str], fps: float = 10, size: int = 480, view: View = "auto",
              title: str | None = None, frame_step: int = 2, colors: int = 64, legend: bool = True) -> Path:
    """A looping animated GIF of the episode (the view is fixed for the whole episode), with a title,
    a legend and a scale bar. ``fps`` is in episode steps per second; every ``frame_step``-th snapshot
    becomes a frame (the last always does), and the frames share one palette of ``colors``: the
    defaults keep a 100-step episode at 480 px to a few hundred KB."""
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not fps > 0:
        raise SwarmtrackError(f"fps must be a number > 0, got {fps!r}")
    if isinstance(frame_step, bool) or not isinstance(frame_step, int) or frame_step < 1:
        raise SwarmtrackError(f"frame_step must be a positive integer, got {frame_step!r}")
    if isinstance(colors, bool) or not isinstance(colors, int) or not 2 <= colors <= 256:
        raise SwarmtrackError(f"colors must be an integer in [2, 256], got {colors!r}")
    traj = _as_trajectory(cfg, history)
    bounds = view_bounds(cfg, traj, view)
    renderer = FrameRenderer(cfg, size, title=title, legend=legend)
    picks = sorted({*range(0, len(traj), frame_step), len(traj) - 1})
    frames = np.stack([renderer.draw(traj, k, bounds) for k in picks])
    indices, palette = _shared_palette(frames, colors)
    duration = 1000.0 * frame_step / fps  # ms per frame, the pillow plugin's unit

    def write(tmp: str) -> None:
        iio.imwrite(tmp, indices, extension=".gif", plugin="pillow", is_batch=True, palette=palette,
                    duration=duration, loop=0)

    return atomic_write_with(path, write)


def plot_episode(cfg: EnvConfig, history: Sequence[Mapping[str, Any]] | Trajectory,
                 path: str | os.PathLike[str], title: str | None = None, view: View = "auto",
                 dpi: int = 120) -> Path:
    """A PNG like the paper's figures 4 and 8: x-y trajectories left, distances over time right."""
    traj = _as_trajectory(cfg, history)
    fig = _episode_figure(cfg, traj, title, view)
    FigureCanvasAgg(fig)

    def write(tmp: str) -> None:
        fig.savefig(tmp, format="png", dpi=dpi, facecolor="white")

    return atomic_write_with(path, write)


def _episode_figure(cfg: EnvConfig, traj: Trajectory, title: str | None, view: View) -> Figure:
    n, m = cfg.n_uavs, cfg.n_targets
    rows = -(-(n + _LEGEND_EXTRA) // _legend_columns(n))  # legend rows under the panels
    fig = Figure(figsize=(13.0, 6.0 + 0.25 * rows), facecolor="white")
    gs = fig.add_gridspec(2, 2, width_ratios=(1.0, 1.3), left=0.06, right=0.985,
                          bottom=(0.08 + 0.04 * rows) * 6.25 / (6.0 + 0.25 * rows), top=0.9,
                          wspace=0.14, hspace=0.22)
    ax = fig.add_subplot(gs[:, 0])
    _plot_trajectories(ax, cfg, traj, view_bounds(cfg, traj, view))

    nearest_target, nearest_uav = episode_distances(cfg, traj)
    steps = traj.t
    ax_t = fig.add_subplot(gs[0, 1] if nearest_uav is not None else gs[:, 1])
    for i in range(n):
        ax_t.plot(steps, nearest_target[:, i], color=uav_color(i), linewidth=1.4)
    ax_t.axhspan(0, cfg.obs_range, color="#2ca02c", alpha=0.08, linewidth=0)
    ax_t.axhline(cfg.obs_range, color="#2ca02c", linestyle="--", linewidth=1.3,
                 label=f"sensing range {cfg.obs_range:g} m (below: tracking)")
    ax_t.set_ylabel("to nearest target (m)")
    ax_t.set_title("UAV-target distance", fontsize=10, pad=4)
    _style_time_axis(ax_t, steps, nearest_target, cfg.obs_range)
    ax_t.legend(fontsize=8, loc="upper right", framealpha=0.9)
    ax_t.set_xlabel("time step")
    if nearest_uav is not None:
        ax_u = fig.add_subplot(gs[1, 1], sharex=ax_t)
        for i in range(n):
            ax_u.plot(steps, nearest_uav[:, i], color=uav_color(i), linewidth=1.4)
        ax_u.axhspan(0, cfg.safe_distance, color=_TRACKED_COLOR, alpha=0.06, linewidth=0)
        ax_u.axhline(cfg.safe_distance, color=_TRACKED_COLOR, linestyle="--", linewidth=1.3,
                     label=f"safe distance {cfg.safe_distance:g} m (below: penalised)")
        ax_u.axhline(cfg.comm_range, color="#1f77b4", linestyle=":", linewidth=1.6,
                     label=f"communication range {cfg.comm_range:g} m")
        ax_u.set_ylabel("to nearest other UAV (m)")
        ax_u.set_title("UAV-UAV distance", fontsize=10, pad=4)
        _style_time_axis(ax_u, steps, nearest_uav, cfg.comm_range)
        ax_u.legend(fontsize=8, loc="upper right", framealpha=0.9)
        ax_u.set_xlabel("time step")
        ax_t.set_xlabel("")
        ax_t.tick_params(labelbottom=False)
    if title is None:
        tracking = 100 * (nearest_target <= cfg.obs_range).mean()
        title = (f"{counted(n, 'UAV')} vs {counted(m, 'target')}, {int(steps[-1] - steps[0])} steps: "
                 f"a UAV has a target in sensing range in {tracking:.0f}% of UAV-steps")
    fig.suptitle(textwrap.fill(title, _TITLE_WIDTH), fontsize=12)  # a long run name would run off the page
    return fig


_LEGEND_EXTRA = 7  # legend entries besides the UAVs
_TITLE_WIDTH = 130  # characters of a 12-point title line across the 13-inch figure


def _legend_columns(n_uavs: int) -> int:
    entries = n_uavs + _LEGEND_EXTRA
    return entries if entries <= 7 else min(-(-entries // 2), 8)  # one row, else two (or more) of <= 8


def _style_time_axis(ax: Any, steps: np.ndarray, values: np.ndarray, line: float) -> None:
    ax.grid(True, color="#dddddd", linewidth=0.6)
    ax.set_xlim(steps[0], max(steps[-1], steps[0] + 1))
    ax.set_ylim(0, max(float(np.max(values)), line) * 1.15)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.tick_params(labelsize=8)


def _plot_trajectories(ax: Any, cfg: EnvConfig, traj: Trajectory, bounds: Bounds) -> None:
    _map_axes(ax, cfg, linewidth=0.6)
    ax.set_xlim(bounds[0], bounds[1])
    ax.set_ylim(bounds[2], bounds[3])
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.tick_params(labelsize=8)
    ax.set_title("trajectories", fontsize=10, pad=4)
    handles: list[Any] = []
    for i in range(cfg.n_uavs):
        c = uav_color(i)
        xy = traj.uav_xy[:, i]
        (line,) = ax.plot(xy[:, 0], xy[:, 1], "-", color=c, linewidth=1.6, zorder=3, label=f"uav_{i}")
        ax.plot(xy[0, 0], xy[0, 1], "o", color=c, markersize=6, markeredgecolor="black",
                markeredgewidth=0.6, zorder=4)
        ax.plot(xy[-1, 0], xy[-1, 1], linestyle="none", marker=_heading_marker(traj.uav_heading[-1, i]),
                markersize=13, markerfacecolor=c, markeredgecolor="black", markeredgewidth=0.7, zorder=5)
        ax.add_patch(Circle((xy[-1, 0], xy[-1, 1]), cfg.obs_range, facecolor=c, alpha=0.1, edgecolor=c,
                            linewidth=0.9, zorder=1))
        handles.append(line)
    tracked = tracked_targets(cfg, traj.uav_xy[-1], traj.target_xy[-1])
    tracker = target_trackers(cfg, traj)
    for j in range(cfg.n_targets):
        xy = traj.target_xy[:, j]
        # each step of a target's path in the colour of the UAV tracking it then (the nearest within
        # sensing range), dashed black while no UAV has it
        ax.plot(xy[:, 0], xy[:, 1], "--", color=_TARGET_COLOR, linewidth=1.0, zorder=2)
        seg = np.stack([xy[:-1], xy[1:]], axis=1)
        held = tracker[1:, j] >= 0
        if held.any():
            ax.add_collection(LineCollection(seg[held], colors=[uav_color(int(i)) for i in tracker[1:, j][held]],
                                             linewidths=4.0, alpha=0.45, zorder=2.5, capstyle="round"))
        ax.plot(xy[0, 0], xy[0, 1], "s", markerfacecolor="white", markeredgecolor=_TARGET_COLOR,
                markersize=5, zorder=4)
        ax.plot(xy[-1, 0], xy[-1, 1], "*", markersize=14, markeredgecolor="black", markeredgewidth=0.6,
                markerfacecolor=_TRACKED_COLOR if tracked[j] else "white", zorder=4)
    handles += [
        Line2D([], [], color=_TARGET_COLOR, linestyle="--", linewidth=1.1, label="target path (no UAV near)"),
        Line2D([], [], color="grey", linewidth=4.0, alpha=0.45, label="target path, tracked (UAV's colour)"),
        Line2D([], [], color="grey", linestyle="none", marker="o", markeredgecolor="black",
               label="UAV start"),
        Line2D([], [], color="grey", linestyle="none", marker=_heading_marker(0.0), markersize=11,
               markeredgecolor="black", label="UAV end (heading)"),
        Line2D([], [], linestyle="none", marker="s", markerfacecolor="white", markeredgecolor=_TARGET_COLOR,
               label="target start"),
        Line2D([], [], linestyle="none", marker="*", markersize=11, markerfacecolor=_TRACKED_COLOR,
               markeredgecolor="black", label="target end (red: tracked)"),
        Circle((0, 0), 1, facecolor="grey", alpha=0.25, edgecolor="grey",
               label=f"sensing range {cfg.obs_range:g} m"),
    ]
    ax.figure.legend(handles=handles, fontsize=8, loc="lower center", ncol=_legend_columns(cfg.n_uavs),
                     framealpha=0.9,
                     columnspacing=1.4, handlelength=2.2, bbox_to_anchor=(0.5, 0.005))


def save_episode(cfg: EnvConfig, history: Sequence[Mapping[str, Any]] | Trajectory,
                 path: str | os.PathLike[str], **kwargs: Any) -> Path:
    """``.png`` -> :func:`plot_episode`, ``.gif`` -> :func:`write_gif` (keyword arguments pass through)."""
    suffix = Path(path).suffix.lower()
    if suffix == ".png":
        return plot_episode(cfg, history, path, **kwargs)
    if suffix == ".gif":
        return write_gif(cfg, history, path, **kwargs)
    raise SwarmtrackError(f"episode output path {str(path)!r} must end in .png or .gif")


__all__ = ["FrameRenderer", "Trajectory", "episode_distances", "nice_length", "plot_episode", "render_frame",
           "save_episode", "target_trackers", "tracked_targets", "uav_color", "view_bounds", "write_gif"]
