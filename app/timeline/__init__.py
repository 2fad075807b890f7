"""The knot-sequence timeline: pick a knot, tie it in the background, replay it step by step.

- :mod:`.recording`: :class:`Recording`, an immutable, validated run (from a
  ``TieResult`` or an uploaded export) with :meth:`Recording.state_at`.
- :mod:`.capture`: per-control-tick capture of what a replay needs (``tie(on_tick=...)``).
- :mod:`.runner`: one background run at a time, with progress.
- :mod:`.player`: the playback / scrub thread (wall clock, drops frames, never falls behind).
- :mod:`.scene`: rope, ring, target loop, field lines, path, grasp markers.
- :mod:`.panel`: :func:`add_timeline_panel`, the dockable panel wiring it all together.
"""

from __future__ import annotations

__all__ = ["add_timeline_panel"]


def add_timeline_panel(*args, **kwargs):
    """See :func:`app.timeline.panel.add_timeline_panel` (imported lazily: viser only when used)."""
    from .panel import add_timeline_panel as add

    return add(*args, **kwargs)
