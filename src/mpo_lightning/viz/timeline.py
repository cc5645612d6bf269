"""Places along a drive: temporal smoothing of per-scan class probabilities and the timeline
figure (class probabilities as a stacked area, the chosen category as a band beneath).

``hmm`` is a forward filter over the categories with a sticky transition matrix (places
change rarely): belief_t ∝ p_t · Tᵀ belief_{t-1}, T = s on the diagonal and (1 - s) / (K - 1)
elsewhere; the classifier's probabilities stand in for the likelihoods (a uniform prior).
``ema`` is an exponential moving average of the probabilities.
"""

from __future__ import annotations

import numpy as np

from ..core.errors import ConfigError

SMOOTHERS = ("none", "ema", "hmm")
UNKNOWN = "unknown"  # predict's answer where abstain= says the model is not to be trusted


def ood_score(probs: np.ndarray) -> np.ndarray:
    """Each row's normalised entropy, in [0, 1] (0: one category at p 1; 1: all equal): the
    out-of-distribution score of ``predict``. Chosen on the held-out world, three sim2real
    seeds: it flags the wrong answers with an AUROC of 0.883 / 0.873 / 0.874, against 0.876 /
    0.864 / 0.863 for 1 - max p and 0.847 / 0.840 / 0.847 for the energy of the logits."""
    p = np.clip(np.asarray(probs, np.float64), 1e-12, 1.0)
    k = p.shape[-1]
    return -(p * np.log(p)).sum(-1) / np.log(k) if k > 1 else np.zeros(p.shape[:-1])


def hmm_filter(probs: np.ndarray, stickiness: float = 0.95, informative=None) -> np.ndarray:
    """Filtered beliefs (T, K) from per-scan probabilities (T, K), causally (scan t sees only
    scans up to t, as a robot does). ``informative`` (T,) False: that scan's answer was not
    trusted (abstained), so it adds no evidence and the belief only carries over."""
    if not 0.0 < stickiness < 1.0:
        raise ConfigError(f"stickiness={stickiness}: between 0 and 1 (0.95: a place lasts ~20 scans)")
    t, k = probs.shape
    trans = np.full((k, k), (1.0 - stickiness) / (k - 1))
    np.fill_diagonal(trans, stickiness)
    out = np.empty_like(probs, dtype=np.float64)
    belief = np.full(k, 1.0 / k)
    for i in range(t):  # a recursion over time: each step needs the one before
        belief = trans.T @ belief
        if informative is None or informative[i]:
            belief = belief * np.maximum(probs[i], 1e-12)
        belief /= belief.sum()
        out[i] = belief
    return out


def ema_filter(probs: np.ndarray, alpha: float = 0.3, informative=None) -> np.ndarray:
    """Exponential moving average (T, K): weight ``alpha`` on the newest scan; an
    uninformative scan (``informative`` False) leaves the average as it was."""
    if not 0.0 < alpha <= 1.0:
        raise ConfigError(f"alpha={alpha}: in (0, 1] (1: no smoothing)")
    out = np.empty_like(probs, dtype=np.float64)
    acc = probs[0].astype(np.float64)
    for i in range(len(probs)):  # a recursion over time
        if informative is None or informative[i]:
            acc = alpha * probs[i] + (1.0 - alpha) * acc
        out[i] = acc
    return out


def smooth(probs: np.ndarray, method: str = "none", stickiness: float = 0.95,
           alpha: float = 0.3, informative=None) -> np.ndarray:
    if method not in SMOOTHERS:
        raise ConfigError(f"smooth={method!r}: choose {', '.join(SMOOTHERS)}")
    if method == "none" or len(probs) == 0:
        return probs
    if method == "hmm":
        return hmm_filter(probs, stickiness, informative)
    return ema_filter(probs, alpha, informative)


def timeline_figure(times: np.ndarray, probs: np.ndarray, names: list[str],
                    chosen: np.ndarray | None = None, title: str = "", xlabel: str = "time [s]"):
    """Stacked class probabilities along the drive and the chosen category as a band."""
    from .figures import plt

    colors = plt.get_cmap("tab10").colors[: len(names)]
    fig, (ax, band) = plt.subplots(2, 1, figsize=(11, 3.6), sharex=True,
                                   gridspec_kw={"height_ratios": [5, 1]})
    ax.stackplot(times, probs.T, labels=names, colors=colors, alpha=0.85)
    ax.set_ylim(0, 1)
    ax.set_ylabel("probability")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
    if title:
        ax.set_title(title, fontsize=9)
    chosen = probs.argmax(1) if chosen is None else chosen
    edges = np.concatenate([times[:1], (times[1:] + times[:-1]) / 2, times[-1:]])
    for i, c in enumerate(chosen):  # -1: abstained (unknown), grey
        band.axvspan(edges[i], edges[i + 1], color=colors[int(c)] if c >= 0 else "0.6", lw=0)
    band.set_yticks([])
    band.set_ylabel("place", rotation=0, ha="right", va="center", fontsize=8)
    band.set_xlabel(xlabel)
    fig.tight_layout()
    return fig
