"""Interactive figures of the report with plotly (Debian: python3-plotly), self-contained: the
page carries plotly.js once (`script()`), each figure is a <div> drawn by it (`div(fig)`),
nothing is fetched from a network. Every point of a per-run figure is one run, and its hover
shows the run's /samples row, sweep row and sample index, so that `basin replay FILE ROW`
re-runs it. `available()` says whether plotly can be imported; without it the report falls
back to the static matplotlib figures (basin.plots) and says so."""

import os
import re

import numpy as np

from . import derived, plots

try:  # an optional dependency: the report works without it
    import plotly.graph_objects as go
    import plotly.io as pio
    import plotly.offline as po
except ImportError:  # pragma: no cover - exercised on machines without plotly
    go = pio = po = None

MAX_POINTS = 20000  # hover points of one curve; beyond, the tails are kept whole (thin_ranks)
TAIL = 0.02  # the fraction of each end of a curve kept point for point when it is thinned
REQUIREMENT_COLOR = "#d1495b"


def available():
    return go is not None


def version():
    import plotly

    return plotly.__version__


def script():
    """A <script> element holding plotly.js itself (several MB, once per page)."""
    return f'<script type="text/javascript">{po.get_plotlyjs()}</script>'


def div(fig, div_id):
    """The figure as <div id="div_id" class="plotly-graph-div"> and the script that draws it
    (plotly.js must be on the page before it). The id replaces plotly's random one, so that
    the same file gives the same page."""
    html = pio.to_html(fig, include_plotlyjs=False, include_mathjax=False, full_html=False,
                       config={"displaylogo": False, "responsive": True}, validate=False)
    made = re.search(r'<div id="([^"]+)" class="plotly-graph-div"', html)
    return html.replace(made.group(1), div_id) if made else html


def thin_ranks(n, cap=MAX_POINTS, tail=TAIL):
    """Indices into a sorted curve of n points to draw: all of them up to cap; beyond, every
    point of the lowest and highest `tail` fraction (where requirements on p99.73 or max are
    read) and an even spread in between. The curve stays exact at every drawn point."""
    if n <= cap:
        return np.arange(n)
    k = int(np.ceil(tail * n))
    mid = np.unique(np.round(np.linspace(k, n - 1 - k, max(2, cap - 2 * k))).astype(int))
    return np.unique(np.concatenate([np.arange(k), mid, np.arange(n - k, n)]))


def _hover(r, metric):
    unit = f" {metric.unit}" if metric.unit else ""
    return (f"<b>run row %{{customdata[0]}}</b> (sweep row %{{customdata[1]}}, sample "
            f"%{{customdata[2]}})<br>{metric.name} = %{{x:.5g}}{unit}<br>fraction ≤ x: "
            f"%{{y:.4f}}<br>replay: basin replay {_js_safe(r.path)} %{{customdata[0]}}"
            "<extra></extra>")


def _js_safe(text):
    """A path for a hover template: no plotly template or HTML syntax in it."""
    return "".join(c for c in os.path.basename(text) if c not in "%{}<>&\"'")


def metric_cdf(r, metric, reqs=()):
    """The interactive CDF of one metric (as basin.plots.metric_cdf): a step curve per sweep
    row whose points are runs, the requirements as dashed (bound) and dotted (quantile) lines."""
    fig = go.Figure()
    index = r.samples["index"].to_numpy() if "index" in r.samples else None
    pos = []
    for s, lab, x, frac, rows in plots.cdf_curves(r, metric):
        keep = thin_ranks(x.size)
        idx = index[rows[keep]] if index is not None else rows[keep]
        custom = np.stack([rows[keep], np.full(keep.size, s), idx], axis=1)
        thinned = "" if keep.size == x.size else f" (hover on {keep.size} of {x.size})"
        fig.add_trace(go.Scatter(x=x[keep], y=frac[keep], mode="lines+markers",
                                 line={"shape": "hv", "width": 1.5}, marker={"size": 4},
                                 name=lab + thinned, customdata=custom,
                                 hovertemplate=_hover(r, metric)))
        pos.append(x[x > 0])
    pos = np.concatenate(pos) if pos else np.array([])
    log = bool(pos.size and pos.max() / pos.min() > 300.0)
    for q in reqs:
        fig.add_vline(x=q.shown_bound(), line={"color": REQUIREMENT_COLOR, "dash": "dash"},
                      annotation_text=f"requirement {q.text}", annotation_position="top left")
        if q.quantile is not None:
            fig.add_hline(y=q.quantile, line={"color": REQUIREMENT_COLOR, "dash": "dot"})
    fig.update_layout(title={"text": f"{plots.title(r)}<br>CDF of {metric.name} over all runs",
                             "font": {"size": 13}},
                      xaxis={"title": plots.metric_axis(metric),
                             "type": "log" if log else "linear"},
                      yaxis={"title": "fraction of all runs ≤ x", "range": [0, 1.02]},
                      height=400, showlegend=True, margin={"l": 60, "r": 20, "t": 70, "b": 50},
                      legend={"x": 1, "xanchor": "right", "y": 0.02, "yanchor": "bottom",
                              "bgcolor": "rgba(255,255,255,0.85)"},
                      template="plotly_white")
    return fig


def attitude_sphere(r):
    """The initial pointing of n on the equal-area projection (as basin.plots.attitude_sphere),
    one marker per run coloured by outcome, for a study without a sweep (with one, the static
    figure's panel per row applies); hover gives the run's row and outcome."""
    v = derived.pointing_orbital(r)
    code = r.field("outcome").astype(int)
    sw = r.samples["sweep_index"].to_numpy()
    X, Y = derived.equal_area(v)
    fig = go.Figure()
    t = np.linspace(0, 2 * np.pi, 200)
    for deg in (45, 90, 135, 180):
        rr = 2.0 * np.sin(np.radians(deg) / 2.0)
        fig.add_trace(go.Scatter(x=rr * np.cos(t), y=rr * np.sin(t), mode="lines",
                                 line={"color": "#999" if deg < 180 else "#000", "width": 1},
                                 hoverinfo="skip", showlegend=False))
    rng = np.random.default_rng(0)
    for c in sorted(set(code.tolist()), key=lambda c: (c != 0, c)):
        sel = np.flatnonzero(code == c)
        if sel.size > plots.MAX_SPHERE_POINTS:
            sel = np.sort(rng.choice(sel, plots.MAX_SPHERE_POINTS, replace=False))
        custom = np.stack([sel, sw[sel]], axis=1)
        fig.add_trace(go.Scatter(
            x=X[sel], y=Y[sel], mode="markers", customdata=custom,
            marker={"size": 5, "color": plots.OUTCOME_COLORS[c % len(plots.OUTCOME_COLORS)]},
            name=f"{r.outcome_names[c]} ({int(np.sum(code == c))})",
            hovertemplate=(f"<b>run row %{{customdata[0]}}</b> (sweep row %{{customdata[1]}})"
                           f"<br>{r.outcome_names[c]}<br>replay: basin replay "
                           f"{_js_safe(r.path)} %{{customdata[0]}}<extra></extra>")))
    fig.update_layout(
        title={"text": f"{plots.title(r)}<br>initial pointing of n in the orbital frame "
                       "(equal-area; centre = target, rim = opposite; circles at 45°, 90°, "
                       "135°)",
               "font": {"size": 13}},
        xaxis={"range": [-2.1, 2.1], "visible": False},
        yaxis={"range": [-2.1, 2.1], "visible": False, "scaleanchor": "x"},
        height=560, template="plotly_white", margin={"l": 20, "r": 20, "t": 80, "b": 20})
    return fig


def probe_ids(html):
    """The ids of the plot <div>s of a page (what a rendering check expects drawn)."""
    return re.findall(r'<div id="([^"]+)" class="plotly-graph-div"', html)

