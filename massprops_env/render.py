"""Episode plots for `SaferEnv.render`: rates, firings, cond and ε against time, and the polhode.

The env keeps one record per interval (see `SaferEnv._frame_record`) and hands the whole
episode so far to `EpisodeRenderer.draw`, which returns one RGB frame of four panels:

1. measured body rates ω (deg/s) of every gyro sample, |ω| and the rate limit;
2. the elementary commands fired in each interval, one row per roll/pitch/yaw/x/y/z family,
   + in the upper half of the row, - in the lower half;
3. cond(Φ) (left axis) and ε(I), ε(R) in percent (right axis), both logarithmic; the
   intervals after which Φ is rank-deficient are shaded and carry no cond;
4. the polhode: the measured rates normalized onto the energy ellipsoid,

       v = ω / sqrt(2 T_r),   T_r = ½ ωᵀ I ω,   so that   vᵀ I v = 1,

   over that ellipsoid (semi-axes 1/sqrt(λ_i) along the eigenvectors of the true I, in
   (kg m²)^-½); coasting traces a polhode, firing moves the body from one to the next.

Every axis has fixed limits (the episode's duration, ±the rate limit, fixed decades), so the
frames of an episode line up as a video and the axes, ticks and legends are drawn once into a
background (again when a new episode brings a new ellipsoid); a frame restores it and draws
only the data (matplotlib's blitting, on an Agg canvas without pyplot). matplotlib is imported
only when a renderer is built, so `import massprops_env.env` does not load it.
"""

from __future__ import annotations

import logging
import math
import os
import sys
from typing import Any

import numpy as np
from gymnasium import logger

from massprops_env.config import EnvConfig
from massprops_env.core.physics.dynamics import kinetic_energy
from massprops_env.core.physics.safer import ROTATION_AXES, TRANSLATION_AXES, SaferModel

FIGSIZE_IN = (8.0, 5.0)
DPI = 80
"""Frames are FIGSIZE_IN * DPI = 640 x 400 pixels."""

FAMILIES = ROTATION_AXES + TRANSLATION_AXES
"""Rows of the firing panel, top to bottom."""

MIN_POLHODE_RATE_DEG_S = 1.0
"""Samples slower than this are left off the polhode: near rest v = ω / sqrt(2 T_r) is noise."""

RATE_COLORS = ("tab:blue", "tab:orange", "tab:green")
PLUS_COLOR, MINUS_COLOR = "tab:blue", "tab:red"
COAST_COLOR, FIRING_COLOR = "tab:blue", "tab:red"
COND_COLOR, EPS_I_COLOR, EPS_R_COLOR = "black", "tab:purple", "tab:olive"
RANK_DEFICIENT_COLOR = "0.85"
_NON_INTERACTIVE_BACKENDS = {"agg", "cairo", "pdf", "pgf", "ps", "svg", "template"}


def _display_available() -> bool:
    """Whether a window could open (on Linux and the BSDs: an X11 or Wayland display is set)."""
    if sys.platform in ("darwin", "win32", "cygwin"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def normalized_rates(
    w: np.ndarray, inertia: np.ndarray, min_rate_deg_s: float = MIN_POLHODE_RATE_DEG_S
) -> np.ndarray:
    """Rates scaled onto the energy ellipsoid: v = ω / sqrt(2 T_r), T_r = ½ ωᵀ I ω.

    Args:
        w: body rates, rad/s (K, 3).
        inertia: inertia matrix, kg m² (3, 3).
        min_rate_deg_s: rows with |ω| below this (deg/s) are NaN.

    Returns:
        v, (kg m²)^-½ (K, 3), with vᵀ I v = 1 on every finite row.
    """
    w = np.asarray(w, dtype=float)
    two_t = 2.0 * kinetic_energy(w, inertia)
    ok = (np.linalg.norm(w, axis=-1) >= math.radians(min_rate_deg_s)) & (two_t > 0)
    v = np.full(w.shape, np.nan)
    v[ok] = w[ok] / np.sqrt(two_t[ok])[:, None]
    return v


def energy_ellipsoid(inertia: np.ndarray, n_lon: int = 25, n_lat: int = 13) -> np.ndarray | None:
    """Grid on the ellipsoid vᵀ I v = 1: sum_i e_i u_i / sqrt(λ_i) for u on a lat-lon sphere.

    Args:
        inertia: inertia matrix, kg m² (3, 3).
        n_lon, n_lat: grid points around and from pole to pole.

    Returns:
        points, (kg m²)^-½ (n_lat, n_lon, 3); None unless ``inertia`` is symmetric positive
        definite (before the first reset the env passes zeros).
    """
    inertia = np.asarray(inertia, dtype=float)
    if not (np.all(np.isfinite(inertia)) and np.allclose(inertia, inertia.T)):
        return None
    moments, axes = np.linalg.eigh(inertia)
    if moments[0] <= 0:
        return None
    lon, lat = np.meshgrid(np.linspace(0, 2 * np.pi, n_lon), np.linspace(0, np.pi, n_lat))
    sphere = np.stack([np.cos(lon) * np.sin(lat), np.sin(lon) * np.sin(lat), np.cos(lat)], -1)
    return (sphere / np.sqrt(moments)) @ axes.T


def _decades(lo: float, hi: float) -> tuple[float, float]:
    """The whole decades enclosing [lo, hi]."""
    return 10.0 ** math.floor(math.log10(lo)), 10.0 ** math.ceil(math.log10(hi))


_log = logging.getLogger("massprops_env")


_LABEL = {"fontsize": 7, "labelpad": 1}
_SMALL_LEGEND = {
    "fontsize": 7,
    "frameon": False,
    "handlelength": 1.3,
    "columnspacing": 0.9,
    "borderaxespad": 0.1,
    "handletextpad": 0.4,
}


def _animated_line(ax, style="-", **kwargs):
    """An empty animated line on ``ax``, filled frame by frame."""
    return ax.plot([], [], style, animated=True, **kwargs)[0]


class EpisodeRenderer:
    """Draws an episode's history (`SaferEnv._frame_record` records) into RGB frames.

    Args:
        config: the env's config (time axis, gyro rate, rate limit, caps, env kind).
        model: the SAFER model whose elementary commands the records name.
    """

    def __init__(self, config: EnvConfig, model: SaferModel):
        self.config = config
        self.model = model
        # display ranges: the rate limit with a margin, cond up to a decade over its cap,
        # ε from the reward's floor to a decade over its cap (values outside sit on the edge)
        self.rate_axis_limit = 1.1 * config.rate_limit_deg_s
        self.cond_range = (1.0, 10.0 ** (math.ceil(config.log10_cond_cap) + 1))
        lo, hi = _decades(config.error_floor_percent, config.error_cap_percent)
        self.eps_range = (lo, 10.0 * hi)
        self._fig = None
        self._frame: np.ndarray | None = None
        self._window: tuple[Any, Any, Any] | None = None  # (pyplot, figure, image) for "human"
        self._warned = False

    # ------------------------------------------------------------------ figure
    def _build(self) -> None:
        """Create the figure, its fixed axes and legends, and the (animated) data artists."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=FIGSIZE_IN, dpi=DPI)
        FigureCanvasAgg(fig)
        grid = fig.add_gridspec(
            3,
            2,
            width_ratios=(1.6, 1.0),
            left=0.075,
            right=0.985,
            bottom=0.155,
            top=0.87,
            hspace=0.1,
            wspace=0.14,
        )
        ax_rates = fig.add_subplot(grid[0, 0])
        ax_fire = fig.add_subplot(grid[1, 0], sharex=ax_rates)
        ax_cond = fig.add_subplot(grid[2, 0], sharex=ax_rates)
        ax_eps = ax_cond.twinx()
        ax_3d = fig.add_subplot(grid[:, 1], projection="3d")
        for ax in (ax_rates, ax_fire, ax_cond, ax_eps):
            ax.tick_params(labelsize=7, length=2, pad=1)
        for ax in (ax_rates, ax_fire):
            ax.tick_params(labelbottom=False)
        ax_rates.set_xlim(0.0, self.config.episode_duration)
        self._build_rates(ax_rates)
        self._build_firings(ax_fire)
        self._build_cond(ax_cond, ax_eps)
        self._build_polhode(fig, ax_3d)
        self._title = fig.suptitle("", fontsize=9, y=0.985, animated=True)
        self._fig, self._ax_3d, self._ax_cond = fig, ax_3d, ax_cond
        self._wireframe = None
        self._inertia_key: bytes | None = None
        self._background = None

    def _build_rates(self, ax_rates) -> None:
        """The rates panel: ω and |ω| with the limit."""
        from matplotlib.lines import Line2D
        from matplotlib.patches import Patch

        config = self.config
        self._rate_lines = [_animated_line(ax_rates, lw=0.9, color=c) for c in RATE_COLORS]
        self._norm_line = _animated_line(ax_rates, "--", lw=0.8, color="0.4")
        for sign in (1.0, -1.0):
            ax_rates.axhline(sign * config.rate_limit_deg_s, color="tab:red", lw=0.6, ls=":")
        ax_rates.set_ylim(-self.rate_axis_limit, self.rate_axis_limit)
        ax_rates.set_ylabel("ω (deg/s)", **_LABEL)
        ax_rates.grid(True, lw=0.3)
        rate_handles = [
            Line2D([], [], color=c, lw=0.9, label=f"ω{a}")
            for a, c in zip("xyz", RATE_COLORS, strict=True)
        ]
        rate_handles += [
            Line2D([], [], color="0.4", lw=0.8, ls="--", label="|ω|"),
            Line2D([], [], color="tab:red", lw=0.6, ls=":", label="limit"),
            Patch(color=PLUS_COLOR, label="+ fired"),
            Patch(color=MINUS_COLOR, label="− fired"),
        ]
        ax_rates.legend(
            handles=rate_handles,
            loc="lower left",
            bbox_to_anchor=(0.0, 1.0),
            ncol=7,
            **_SMALL_LEGEND,
        )

    def _build_firings(self, ax_fire) -> None:
        """The firings panel: one row per family, + above - (the y axis points down)."""
        from matplotlib.collections import PolyCollection

        self._bars = PolyCollection([], edgecolors="none", animated=True)
        ax_fire.add_collection(self._bars)
        ax_fire.set_ylim(len(FAMILIES), 0.0)
        ax_fire.set_yticks(np.arange(len(FAMILIES)) + 0.5, FAMILIES)
        ax_fire.tick_params(axis="y", length=0)
        for row in range(1, len(FAMILIES)):
            ax_fire.axhline(row, color="0.8", lw=0.4)
        ax_fire.grid(True, axis="x", lw=0.3)
        ax_fire.set_ylabel("fired", **_LABEL)

    def _build_cond(self, ax_cond, ax_eps) -> None:
        """The conditioning panel: cond(Φ) and ε, with the rank-deficient stretches."""
        from matplotlib.collections import PolyCollection
        from matplotlib.lines import Line2D
        from matplotlib.patches import Patch
        from matplotlib.ticker import NullLocator
        from matplotlib.transforms import blended_transform_factory

        config = self.config
        self._deficient = PolyCollection(
            [],
            facecolors=RANK_DEFICIENT_COLOR,
            edgecolors="none",
            animated=True,
            transform=blended_transform_factory(ax_cond.transData, ax_cond.transAxes),
        )
        ax_cond.add_collection(self._deficient)
        self._cond_line = _animated_line(ax_cond, ".-", ms=2.5, lw=0.9, color=COND_COLOR)
        self._eps_lines = {
            "eps_I": _animated_line(ax_eps, ".-", ms=2.5, lw=0.9, color=EPS_I_COLOR),
            "eps_R": _animated_line(ax_eps, ".-", ms=2.5, lw=0.9, color=EPS_R_COLOR),
        }
        for ax, limits in ((ax_cond, self.cond_range), (ax_eps, self.eps_range)):
            ax.set_yscale("log")
            ax.set_ylim(*limits)
            ax.yaxis.set_minor_locator(NullLocator())
        ax_cond.set_ylabel("cond(Φ)", **_LABEL)
        ax_eps.set_ylabel("ε (%)", **_LABEL)
        ax_cond.set_xlabel("t (s)", **_LABEL)
        ax_cond.grid(True, lw=0.3)
        handles = [
            Line2D([], [], color=COND_COLOR, lw=0.9, label="cond(Φ)"),
            Line2D([], [], color=EPS_I_COLOR, lw=0.9, label="ε(I)"),
        ]
        if config.estimate_com:
            handles.append(Line2D([], [], color=EPS_R_COLOR, lw=0.9, label="ε(R)"))
        handles.append(Patch(color=RANK_DEFICIENT_COLOR, label="Φ rank-deficient"))
        ax_cond.legend(
            handles=handles,
            loc="upper right",
            bbox_to_anchor=(1.0, -0.2),
            ncol=len(handles),
            **_SMALL_LEGEND,
        )

    def _build_polhode(self, fig, ax_3d) -> None:
        """The polhode panel (the ellipsoid goes in with the first inertia matrix)."""
        from matplotlib.lines import Line2D

        ax_3d.set_box_aspect((1.0, 1.0, 1.0), zoom=1.15)
        ax_3d.view_init(elev=22.0, azim=-55.0)
        for axis, name in zip((ax_3d.xaxis, ax_3d.yaxis, ax_3d.zaxis), "xyz", strict=True):
            axis.set_ticklabels([])
            axis.set_label_text(f"v{name}", fontsize=7)
            axis.labelpad = -12
            axis.set_pane_color((1.0, 1.0, 1.0, 0.0))
        ax_3d.tick_params(length=0)
        ax_3d.set_title("polhode on vᵀIv = 1,  v = ω/√(2T)", fontsize=7, pad=-4)
        self._paths = {
            "coast": ax_3d.plot([], [], [], lw=1.0, color=COAST_COLOR, animated=True)[0],
            "firing": ax_3d.plot([], [], [], lw=1.0, color=FIRING_COLOR, animated=True)[0],
        }
        self._now = ax_3d.plot([], [], [], "o", ms=3.5, color="black", animated=True)[0]
        fig.legend(
            handles=[
                Line2D([], [], color=COAST_COLOR, lw=1.0, label="coast"),
                Line2D([], [], color=FIRING_COLOR, lw=1.0, label="firing"),
                Line2D([], [], color="black", marker="o", ms=3.5, ls="none", label="now"),
            ],
            loc="lower center",
            bbox_to_anchor=(0.8, 0.01),
            ncol=3,
            **_SMALL_LEGEND,
        )

    def _set_ellipsoid(self, inertia: np.ndarray) -> bool:
        """Put the energy ellipsoid of ``inertia`` in the background (when it changed).

        Returns False (and draws none) unless ``inertia`` is symmetric positive definite, as
        before the first reset, when it is all zeros.
        """
        key = inertia.tobytes()
        if key == self._inertia_key:
            return self._wireframe is not None
        self._inertia_key, self._background = key, None
        if self._wireframe is not None:
            self._wireframe.remove()
            self._wireframe = None
        surface = energy_ellipsoid(inertia)
        if surface is None:
            return False
        self._wireframe = self._ax_3d.plot_wireframe(
            *np.moveaxis(surface, -1, 0), rstride=1, cstride=1, color="0.7", lw=0.3
        )
        extent = float(np.abs(surface).max()) * 1.02  # about the longest semi-axis
        for set_limits in (self._ax_3d.set_xlim, self._ax_3d.set_ylim, self._ax_3d.set_zlim):
            set_limits(-extent, extent)
        return True

    # ------------------------------------------------------------------ panels
    def _sample_times(self, record: dict[str, Any]) -> np.ndarray:
        """Times of a record's gyro samples, s: t - interval + (k + 1) dt."""
        k = np.arange(1, record["samples"].shape[0] + 1)
        return record["t"] - self.config.decision_interval + k / self.config.gyro_rate_hz

    def _update_rates(self, stepped: list[dict[str, Any]]) -> None:
        if stepped:
            t = np.concatenate([self._sample_times(r) for r in stepped])
            w = np.degrees(np.concatenate([r["samples"] for r in stepped]))
        else:
            t, w = np.zeros(0), np.zeros((0, 3))
        for i, rate_line in enumerate(self._rate_lines):
            rate_line.set_data(t, w[:, i])
        self._norm_line.set_data(t, np.linalg.norm(w, axis=1))

    def _update_firings(self, history: list[dict[str, Any]]) -> None:
        verts, colors = [], []
        for record in history[1:]:
            t1 = record["t"]
            t0 = t1 - self.config.decision_interval
            for part in record["fired"]:
                plus = part[0] == "+"
                y0 = FAMILIES.index(part[1:]) + (0.1 if plus else 0.5)
                verts.append(((t0, y0), (t1, y0), (t1, y0 + 0.4), (t0, y0 + 0.4)))
                colors.append(PLUS_COLOR if plus else MINUS_COLOR)
        self._bars.set_verts(verts)
        self._bars.set_facecolor(colors)

    def _update_estimator(self, history: list[dict[str, Any]]) -> None:
        interval = self.config.decision_interval
        t = np.array([r["t"] for r in history], dtype=float)
        deficient = np.array([r["rank_deficient"] for r in history], dtype=bool)
        cond = np.clip(np.array([r["cond"] for r in history], dtype=float), *self.cond_range)
        cond[deficient] = np.nan
        self._cond_line.set_data(t, cond)
        self._deficient.set_verts(
            [
                ((r["t"] - interval, 0.0), (r["t"], 0.0), (r["t"], 1.0), (r["t"] - interval, 1.0))
                for r in history[1:]
                if r["rank_deficient"]
            ]
        )
        for key, eps_line in self._eps_lines.items():
            eps = np.array([np.nan if r[key] is None else r[key] for r in history], dtype=float)
            eps_line.set_data(t, np.clip(eps, *self.eps_range))

    def _update_polhode(self, stepped: list[dict[str, Any]], inertia: np.ndarray) -> None:
        pieces: dict[str, list[np.ndarray]] = {"coast": [], "firing": []}
        last = np.full((1, 3), np.nan)
        if self._set_ellipsoid(inertia):
            gap = np.full((1, 3), np.nan)
            for record in stepped:
                v = normalized_rates(record["samples"], inertia)
                # a piece starts where the previous interval ended, so the path stays joined
                pieces["firing" if record["fired"] else "coast"] += [last, v, gap]
                last = v[-1:]
        for kind, path_line in self._paths.items():
            path = np.concatenate(pieces[kind]) if pieces[kind] else np.zeros((0, 3))
            path_line.set_data_3d(path[:, 0], path[:, 1], path[:, 2])
        now = last if np.all(np.isfinite(last)) else np.zeros((0, 3))
        self._now.set_data_3d(now[:, 0], now[:, 1], now[:, 2])

    def _title_text(self, history: list[dict[str, Any]]) -> str:
        kind = "inertia + c.m." if self.config.estimate_com else "inertia"
        if not history:
            return f"SAFER {kind}: not reset"
        last = history[-1]
        text = f"SAFER {kind}    t = {last['t']:g} s    ε(I) = {last['eps_I']:.3g} %"
        if last["eps_R"] is not None:
            text += f"    ε(R) = {last['eps_R']:.3g} %"
        if last["rank_deficient"]:
            return text + "    Φ rank-deficient"
        return text + f"    cond(Φ) = {last['cond']:.3g}"

    # ------------------------------------------------------------------ API
    def draw(self, history: list[dict[str, Any]], inertia: np.ndarray) -> np.ndarray:
        """Draw ``history`` and return the frame.

        Args:
            history: the episode so far: the reset record, then one record per step (keys
                ``t``, ``samples``, ``fired``, ``cond``, ``eps_I``, ``eps_R``,
                ``rank_deficient``); empty before the first reset.
            inertia: the episode's true inertia matrix, kg m² (3, 3).

        Returns:
            a new uint8 RGB array (H, W, 3).
        """
        if self._fig is None:
            self._build()
        fig, canvas = self._fig, self._fig.canvas
        stepped = [r for r in history if r["samples"] is not None]
        self._update_rates(stepped)
        self._update_firings(history)
        self._update_estimator(history)
        self._update_polhode(stepped, np.asarray(inertia, dtype=float))
        self._title.set_text(self._title_text(history))
        if self._background is None:
            canvas.draw()  # everything but the animated artists
            self._background = canvas.copy_from_bbox(fig.bbox)
        else:
            canvas.restore_region(self._background)
        for artist in (
            self._deficient,
            *self._rate_lines,
            self._norm_line,
            self._bars,
            self._cond_line,
            *self._eps_lines.values(),
            *self._paths.values(),
            self._now,
            self._title,
        ):
            fig.draw_artist(artist)
        self._frame = np.asarray(canvas.buffer_rgba())[..., :3].copy()
        return self._frame

    def _no_display(self, why: str, expected: bool = False) -> None:
        """Stop trying to show frames; say why once (a warning unless ``expected``)."""
        if not self._warned:
            self._warned = True
            message = f"render_mode='human': {why}; frames are not shown"
            # A machine with no display at all (a server, CI) is not a misconfiguration: say
            # it at info level (Python logging), so checkers that try every mode stay quiet.
            (_log.info if expected else logger.warn)(message)

    @property
    def can_show(self) -> bool:
        """False once showing frames has been found impossible (human mode then skips drawing)."""
        return not self._warned

    def show(self) -> None:
        """Show the last frame in a window (render_mode "human").

        Without any display it says so once at info level; with a display that cannot be
        used (a non-interactive backend, a broken window) it warns once.
        """
        if self._frame is None or self._warned:
            return
        if self._window is None and not _display_available():
            self._no_display(
                "no display is available (DISPLAY and WAYLAND_DISPLAY are unset)", expected=True
            )
            return
        try:
            if self._window is None or not self._window[0].fignum_exists(self._window[1].number):
                import matplotlib.pyplot as plt

                backend = str(plt.get_backend()).lower()
                if backend in _NON_INTERACTIVE_BACKENDS:
                    self._no_display(f"matplotlib's backend {backend!r} is not interactive")
                    return
                height, width = self._frame.shape[:2]
                window = plt.figure(figsize=(width / DPI, height / DPI), dpi=DPI)
                ax = window.add_axes((0.0, 0.0, 1.0, 1.0))
                ax.set_axis_off()
                self._window = (plt, window, ax.imshow(self._frame))
            else:
                self._window[2].set_data(self._frame)
            self._window[0].pause(1e-3)
        except Exception as error:  # a broken display must not end the episode
            self._no_display(f"showing the frame failed ({type(error).__name__}: {error})")

    def close(self) -> None:
        """Release the figure and the window, if one is open; safe to call again."""
        if self._window is not None:
            plt, window, _ = self._window
            self._window = None
            try:
                plt.close(window)
            except Exception:  # the GUI may have taken the window with it
                pass
        if self._fig is not None:
            self._fig.clear()
            self._fig = None
        self._frame = None
