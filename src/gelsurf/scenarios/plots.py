"""The PNG figures of the scenarios (matplotlib, no display needed)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def free_swelling(series, tau, target, out, name):
    """Stretch and bath potential against t / (L^2/c_v), with the `eq:chemeq2` asymptote."""
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4))
    t = [ti / tau for ti in series["t"]]
    ax.semilogx(t, series["stretch"], "o-", ms=3, label="finite elements: $(V/V_0)^{1/3}$")
    ax.axhline(target, color="k", ls="--", label="free-swelling equilibrium (eq. chemeq2)")
    ax.set_xlabel("$t\\,c_v/L^2$")
    ax.set_ylabel("stretch $\\lambda$ from the reference state")
    ax.legend()
    ax.set_title("gel relaxing to a new bath")
    bx.semilogx(t, series["mu_bath"], "-", color="C1")
    bx.set_xlabel("$t\\,c_v/L^2$")
    bx.set_ylabel("bath chemical potential $\\mu_e$ [J/mol]")
    bx.set_title("bath exchange")
    fig.tight_layout()
    out.save_figure(fig, name, dpi=120)
    plt.close(fig)
