"""The warning for a packet with fewer modes than J compares (numpy-free, so `cmr-kb identify` stays light)."""

from __future__ import annotations

__all__ = ["mode_count_warning"]


def mode_count_warning(found: int, needed: int, top_hz: float | None = None) -> str | None:
    """A warning when a packet holds fewer modes (``found``) than J compares (``needed``).

    ``top_hz``: the highest frequency measured [Hz], when known (the band the modes were sought in).
    """
    if found >= needed:
        return None
    band = f" up to {top_hz:.4g} Hz, the highest frequency measured" if top_hz is not None else ""
    return (
        f"{found} mode(s){band}, fewer than the {needed} J compares (the knowledge file's modes): "
        f"the sample rate or the band is too low, and J on {found} mode(s) can match the wrong model"
    )
