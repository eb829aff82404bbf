"""Figure of a worst-leader search: F's path in L's frame, the leader input, h_k(t).

Drawn from the exact-law replay only (never from the solver's smoothed model). Rendered to
bytes (SVG without date and with fixed ids, or PNG) so the caller writes the file atomically.
"""

from __future__ import annotations

import io

import numpy as np
from viscert.reachability.falsify import Falsification
from viscert.report.figures import SVG_SALT


def falsify_figure(result: Falsification, fmt: str) -> bytes:
    """The figure of ``result`` as SVG or PNG bytes (``fmt`` "svg" or "png")."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    replay = result.replay
    q = np.array(replay.q)
    h = np.array(replay.h)
    fig, (path_ax, input_ax, h_ax) = plt.subplots(1, 3, figsize=(13, 3.8))
    path_ax.plot(q[:, 0], q[:, 1], "tab:blue", lw=1.2, label="F (replay)")
    path_ax.plot([q[0, 0]], [q[0, 1]], "go", ms=5, label="start")
    if replay.leaves_K:
        path_ax.plot([q[-1, 0]], [q[-1, 1]], "rx", ms=8, label="leaves K")
    path_ax.plot([0], [0], "k^", ms=7, label="L")
    path_ax.set_aspect("equal", adjustable="datalim")
    path_ax.set_xlabel("x [m] (leader frame)")
    path_ax.set_ylabel("y [m]")
    path_ax.legend(fontsize=7)
    times = np.array(result.signal.times)
    u = [v[0] for v in result.signal.inputs]
    w = [v[1] for v in result.signal.inputs]
    input_ax.step(times, [*u, u[-1]], where="post", label="u_L [m/s]")
    input_ax.step(times, [*w, w[-1]], where="post", label="w_L [rad/s]")
    input_ax.set_xlabel("t [s]")
    input_ax.set_title("leader input")
    input_ax.legend(fontsize=7)
    for k, name in enumerate(("h1", "h2", "h3")):
        h_ax.plot(replay.t, h[:, k], lw=1.0, label=name)
    h_ax.axhline(0.0, color="k", lw=0.8)
    h_ax.set_xlabel("t [s]")
    h_ax.set_title("h_k along the exact replay")
    h_ax.legend(fontsize=7)
    fig.tight_layout()
    buffer = io.BytesIO()
    with matplotlib.rc_context({"svg.hashsalt": SVG_SALT}):
        metadata = {"Date": None} if fmt == "svg" else {"Software": None}
        fig.savefig(buffer, format=fmt, dpi=100, metadata=metadata)
    plt.close(fig)
    return buffer.getvalue()
