"""checkpoint.pt: plain types and state_dicts only, loadable with ``torch.load(weights_only=True)``.

Contents: ``format``, ``model_kwargs`` (enough to rebuild the network), the trainer state
(online and target weights, optimiser, replay, counters, ε, generator states), the training
config and scenario as plain dicts, the agent name, the field's shape and SHA-256, versions.
"""

from __future__ import annotations

from pathlib import Path

import torch

from auvplan import files
from auvplan.agents.networks import QNetwork, build_network
from auvplan.errors import InputError, OutputError, brief, first_line

FORMAT = "auvplan-checkpoint/1"


def save(path: Path, payload: dict) -> Path:
    """Write ``payload`` (plus the format tag) atomically with ``torch.save``."""
    path = Path(path)
    try:
        with files.atomic_path(path) as tmp:
            torch.save({"format": FORMAT, **payload}, tmp)
    except (OSError, RuntimeError) as err:  # torch reports a full disk as RuntimeError
        raise OutputError(f"{path}: cannot write the checkpoint ({err.strerror or first_line(err)})") from err
    return path


def load(path: str | Path, device: torch.device | str = "cpu") -> dict:
    """Read a checkpoint safely; a missing, corrupt, truncated or foreign file is an :class:`InputError`."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such checkpoint")
    if path.stat().st_size == 0:
        raise InputError(f"{path}: not a readable checkpoint (empty file)")
    try:
        payload = torch.load(path, map_location=device, weights_only=True)
    except Exception as err:  # torch raises RuntimeError, UnpicklingError, KeyError, EOFError… for damaged files
        raise InputError(f"{path}: not a readable checkpoint (corrupt or truncated: {first_line(err)})") from err
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        found = brief(payload.get("format") if isinstance(payload, dict) else None)
        raise InputError(f"{path}: not an auvplan checkpoint (format {found}, expected {FORMAT!r})")
    missing = [key for key in ("model_kwargs", "trainer", "n_auv") if key not in payload]
    if missing:
        raise InputError(f"{path}: damaged checkpoint: {', '.join(missing)} missing")
    return payload


def network_from(payload: dict, which: str = "online") -> QNetwork:
    """The network of a loaded checkpoint, rebuilt from its kwargs with its weights."""
    try:
        net = build_network(payload["model_kwargs"])
        net.load_state_dict(payload["trainer"][which])
    except (KeyError, TypeError, ValueError, RuntimeError) as err:
        raise InputError(f"damaged checkpoint: the network cannot be rebuilt ({type(err).__name__}: {first_line(err)})") from err
    return net


def check_compatible(payload: dict, path: Path, global_shape, n_auv: int) -> None:
    """Refuse a checkpoint trained on a field grid or fleet size other than the one given."""
    trained_shape = tuple(payload["model_kwargs"]["global_shape"])
    if trained_shape != tuple(global_shape):
        raise InputError(
            f"{path}: trained on a field of shape {trained_shape} (channels, layers, lat, lon); this field is {tuple(global_shape)}"
        )
    if int(payload["n_auv"]) != n_auv:
        raise InputError(f"{path}: trained for {payload['n_auv']} AUVs; this scenario has {n_auv}")
