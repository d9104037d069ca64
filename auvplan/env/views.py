"""What the adapters (Gymnasium, vector, Stable-Baselines3, PettingZoo) put in an observation.

:class:`~auvplan.env.fleet.FleetEnv` observes ``{frame, local, self}``: the global field is held
once (``env.global_frames``) and an observation carries only its frame index. The adapters offer
the same, optionally with a coarse summary of the global frame, and the PettingZoo adapter also
the whole frame per agent (what multi-agent libraries copy into every agent's tensors):

========== ===================================================================================
view       an agent's observation
========== ===================================================================================
global     ``global`` (3, L, H, W) — the current frame of the field — ``local``, ``self``
           (PettingZoo only; its default, as before issue #26)
local      ``frame`` (the index into ``global_frames``), ``local``, ``self``: 383 numbers an AUV
summary    ``local`` plus ``summary`` (3, 4, 4, 4): the block means of the current frame
           (:func:`~auvplan.env.observation.summary_frames`): 575 numbers an AUV
========== ===================================================================================
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from auvplan.env.observation import summary_frames
from auvplan.env.spaces import summary_space

VIEWS = ("global", "local", "summary")


def checked_view(view: str, allowed: tuple[str, ...]) -> str:
    """``view`` if it is one of ``allowed``, else a one-line :class:`ValueError` naming them."""
    if view not in allowed:
        raise ValueError(f"observation: {view!r} is not one of {', '.join(allowed)}")
    return view


class SummaryView:
    """Adds the coarse summary of the current frame to FleetEnv's batched observations (``summary: true``),
    or nothing.

    Parameters
    ----------
    global_frames
        ``(T, 3, L, H, W)``, the environment's field.
    summary
        Whether to add it.

    Attributes
    ----------
    frames
        ``(T, 3, 4, 4, 4)`` float32, every frame's summary (None without it).
    """

    def __init__(self, global_frames: np.ndarray, summary: bool):
        self.frames = summary_frames(global_frames) if summary else None

    def space(self, space: spaces.Dict, lead: tuple[int, ...] = ()) -> spaces.Dict:
        """``space`` with the summary's box of ``lead + (3, 4, 4, 4)``, if any."""
        if self.frames is None:
            return space
        return spaces.Dict({**space.spaces, "summary": summary_space(self.frames, lead)})

    def __call__(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """``obs`` (batched, ``frame`` ``(n_envs,)``) with ``summary`` ``(n_envs, 3, 4, 4, 4)``, if any."""
        if self.frames is None:
            return obs
        return obs | {"summary": self.frames[obs["frame"]]}
