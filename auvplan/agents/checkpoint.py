"""checkpoint.pt: plain types and state_dicts only, loadable with ``torch.load(weights_only=True)``.

Contents: ``format``, ``model_kwargs`` (enough to rebuild the network), the trainer state
(online and target weights, optimiser, replay, counters, ε, generator states), the training
config and scenario as plain dicts, the agent name, the seed, the field's shape and SHA-256, versions.

This module alone reads those keys: :func:`load` checks the archive (its declared sizes), the
format tag and the whole metadata once, and returns a :class:`Checkpoint` whose typed
:class:`RunRecord` every caller (plan, train's resume, sweep, report) uses instead of raw keys.
"""

from __future__ import annotations

import pickle
import zipfile
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import torch

from auvplan import files
from auvplan.agents.config import NetworkConfig, TrainConfig
from auvplan.agents.networks import QNetwork, build_network
from auvplan.env.scenario import Scenario
from auvplan.errors import ConfigError, InputError, OutputError, brief, first_line
from auvplan.schema import from_dict, plain

FORMAT = "auvplan-checkpoint/1"
# an archive may declare at most this many bytes of content per byte of file (torch stores its entries uncompressed)
MAX_EXPANSION, EXPANSION_SLACK = 2, 1 << 20
BYTES_PER_PARAMETER = 2  # the least a stored weight takes (bfloat16): a network larger than its file's content is refused
MAX_PARAMETERS = 100_000_000  # of a network trained here (the paper's network on a 300 × 300 grid has 95 M)


@dataclass(frozen=True)
class ModelShape:
    """``model_kwargs``: what :class:`~auvplan.agents.networks.QNetwork` is built from.

    Attributes
    ----------
    global_shape
        ``(C_g, L, H, W)`` of one global frame.
    self_dim, n_actions
        Length of the self state and size of the action set.
    network
        Widths and core (:class:`~auvplan.agents.config.NetworkConfig`).
    """

    global_shape: tuple[int, int, int, int]
    self_dim: int
    n_actions: int
    network: NetworkConfig

    def problems(self) -> list[str]:
        """Non-positive sizes, each message starting with its key."""
        sizes = {"global_shape": min(self.global_shape), "self_dim": self.self_dim, "n_actions": self.n_actions}
        return [f"{key}: must be positive" for key, value in sizes.items() if value < 1]

    def kwargs(self) -> dict:
        """The plain ``model_kwargs`` of :func:`~auvplan.agents.networks.build_network`."""
        return {"global_shape": list(self.global_shape), "self_dim": self.self_dim, "n_actions": self.n_actions,
                "network": plain(asdict(self.network))}

    def parameters(self) -> int:
        """Parameters of the network, counted on torch's ``meta`` device (nothing is allocated)."""
        with torch.device("meta"):
            net = build_network(self.kwargs())
        return sum(p.numel() for p in net.parameters())


@dataclass(frozen=True)
class RunRecord:
    """What a checkpoint says about its run, typed and checked (see :func:`load`).

    Attributes
    ----------
    model_kwargs
        The network's shape and widths.
    n_auv
        Fleet size it was trained for.
    agent
        Paper name of the agent (``GE-D3QN`` …).
    config, scenario
        The training config and scenario (None in a file written by other code, e.g. a benchmark).
    seed
        The run's seed.
    field_sha256, field_shape
        The training field's hash and ``(C_g, L, H, W)``.
    episodes
        Episodes trained (the trainer state's counter), when the file holds it.
    """

    model_kwargs: ModelShape
    n_auv: int
    agent: str = "learned"
    config: TrainConfig | None = None
    scenario: Scenario | None = None
    seed: int | None = None
    field_sha256: str | None = None
    field_shape: tuple[int, int, int, int] | None = None
    episodes: int | None = None

    def problems(self) -> list[str]:
        """Values out of range or at odds with each other, each message starting with its key."""
        found = [] if self.n_auv >= 1 else [f"n_auv: must be at least 1, got {self.n_auv}"]
        if self.scenario is not None and self.scenario.n_auv != self.n_auv:
            found.append(f"n_auv: {self.n_auv}, but its scenario has {self.scenario.n_auv} AUVs")
        if self.seed is not None and self.seed < 0:
            found.append(f"seed: must not be negative, got {self.seed}")
        if self.episodes is not None and self.episodes < 0:
            found.append(f"episodes: must not be negative, got {self.episodes}")
        return found

    @property
    def core(self) -> str:
        """The recurrent core (``gru``, ``lstm``, ``rnn``, ``none`` …)."""
        return self.model_kwargs.network.core

    @property
    def sampling(self) -> str:
        """The sampling term of the training scenario's reward (``gradient`` when the file has no scenario)."""
        return self.scenario.rewards.sampling if self.scenario is not None else "gradient"

    @property
    def precision(self) -> str:
        """The precision of the training updates (``float32`` when the file has no config)."""
        return self.config.precision if self.config is not None else "float32"

    @property
    def masked(self) -> bool:
        """Whether the policy was trained (and so plans) with the action mask."""
        return self.config is not None and self.config.action_mask

    def required(self, path: Path, purpose: str, *keys: str) -> RunRecord:
        """Self, or an :class:`InputError` naming the first of ``keys`` the file lacks (``purpose``: what needs it)."""
        missing = [key for key in keys if getattr(self, key) is None]
        if missing:
            raise InputError(f"{path}: damaged checkpoint: {missing[0]} is missing, and {purpose} needs it")
        return self


@dataclass(frozen=True)
class Checkpoint:
    """A loaded checkpoint: its file, its :class:`RunRecord` and the trainer state (weights, optimiser, replay …)."""

    path: Path
    record: RunRecord
    trainer: dict

    def network(self, which: str = "online") -> QNetwork:
        """The network, rebuilt from the record with the ``which`` weights of the trainer state."""
        return network_from({"model_kwargs": self.record.model_kwargs.kwargs(), "trainer": self.trainer}, which, self.path)

    def check_compatible(self, global_shape, n_auv: int) -> None:
        """Refuse a checkpoint trained on a field grid or fleet size other than the one given."""
        trained = tuple(self.record.model_kwargs.global_shape)
        if trained != tuple(global_shape):
            raise InputError(f"{self.path}: trained on a field of shape {trained} (channels, layers, lat, lon); "
                             f"this field is {tuple(global_shape)}")
        if self.record.n_auv != n_auv:
            raise InputError(f"{self.path}: trained for {self.record.n_auv} AUVs; this scenario has {n_auv}")

    def restore(self, trainer) -> None:
        """Load the trainer state into ``trainer`` (a :class:`~auvplan.agents.trainer.Trainer`) to resume."""
        try:
            trainer.load_state_dict(self.trainer)
        except (KeyError, TypeError, ValueError, RuntimeError, AttributeError, IndexError) as err:
            raise InputError(f"{self.path}: damaged checkpoint: the trainer state cannot be restored "
                             f"({type(err).__name__}: {first_line(err)})") from err


def save(path: Path, payload: dict) -> Path:
    """Write ``payload`` (plus the format tag) atomically with ``torch.save``."""
    path = Path(path)
    try:
        with files.atomic_path(path) as tmp:
            torch.save({"format": FORMAT, **payload}, tmp)
    except RuntimeError as err:  # torch reports a full disk as RuntimeError (an OSError: atomic_path's OutputError)
        raise OutputError(f"{path}: cannot write the checkpoint ({files.reason(err)})") from err
    return path


def load(path: str | Path, device: torch.device | str = "cpu") -> Checkpoint:
    """Read a checkpoint safely and check all of it; a missing, corrupt, truncated, oversized or foreign file,
    or one whose metadata is malformed, is an :class:`InputError` naming the file and the key."""
    path = Path(path)
    payload = _payload(path, device)
    trainer = payload.get("trainer")
    if not isinstance(trainer, dict) or not isinstance(trainer.get("online"), dict):
        raise InputError(f"{path}: damaged checkpoint: trainer: expected a mapping holding the 'online' weights")
    _check_finite(trainer["online"], path)
    record = _record(payload, path)
    _check_size(record, path)
    return Checkpoint(path, record, trainer)


def _payload(path: Path, device) -> dict:
    """The raw dictionary of a checkpoint file, after the archive's declared sizes are checked."""
    if not path.is_file():
        raise InputError(f"{path}: no such checkpoint")
    size = path.stat().st_size
    if size == 0:
        raise InputError(f"{path}: not a readable checkpoint (empty file)")
    _check_archive(path, size)
    try:
        payload = torch.load(path, map_location=device, weights_only=True)
    except pickle.UnpicklingError as err:
        raise InputError(f"{path}: not a readable checkpoint: it holds objects that are not plain data or weights "
                         f"({first_line(err, 80)}); refused for safety, since loading them could run code") from err
    except Exception as err:  # torch raises RuntimeError, KeyError, EOFError… for damaged files
        raise InputError(f"{path}: not a readable checkpoint (corrupt or truncated: {first_line(err)})") from err
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        found = brief(payload.get("format") if isinstance(payload, dict) else None)
        raise InputError(f"{path}: not an auvplan checkpoint (format {found}, expected {FORMAT!r})")
    missing = [key for key in ("model_kwargs", "trainer", "n_auv") if key not in payload]
    if missing:
        raise InputError(f"{path}: damaged checkpoint: {', '.join(missing)} missing")
    return payload


def _check_finite(weights: dict, path: Path) -> None:
    """Refuse weights holding NaN or ±inf (a diverged run): the policy would score every action NaN and always take action 0."""
    for name, tensor in weights.items():
        if isinstance(tensor, torch.Tensor) and tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
            raise InputError(f"{path}: damaged checkpoint: the weights trainer.online.{name} hold NaN or infinite values "
                             "(a diverged training run?); use an earlier checkpoint")


def _check_archive(path: Path, size: int) -> None:
    """Refuse a file that is no zip archive (torch's format since 1.6) or whose entries declare far more bytes
    than the file holds (a zip bomb), before torch allocates them."""
    try:
        with zipfile.ZipFile(path) as archive:
            declared = sum(info.file_size for info in archive.infolist())
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as err:
        raise InputError(f"{path}: not a readable checkpoint (corrupt or truncated: not a torch archive, {first_line(err, 60)})") from err
    if declared > MAX_EXPANSION * size + EXPANSION_SLACK:
        raise InputError(f"{path}: not a readable checkpoint: its archive declares {declared / 2**20:,.0f} MiB of contents in a file of "
                         f"{size / 2**20:,.1f} MiB (torch stores its entries uncompressed); refused (a zip bomb?)")


def _record(payload: dict, path: Path) -> RunRecord:
    """The typed record of a raw payload; a malformed key is an :class:`InputError` naming it."""
    data: dict[str, Any] = {key: payload[key] for key in ("model_kwargs", "n_auv", "agent", "config", "seed", "field_sha256", "field_shape")
                            if payload.get(key) is not None}
    scenario = payload.get("scenario")
    if scenario is not None:
        data["scenario"] = {k: v for k, v in scenario.items() if k != "source"} if isinstance(scenario, dict) else scenario
    counters = payload["trainer"].get("counters") if isinstance(payload["trainer"], dict) else None
    if isinstance(counters, dict) and "episodes" in counters:
        data["episodes"] = counters["episodes"]
    try:
        record = from_dict(RunRecord, data, f"{path}: damaged checkpoint")
    except ConfigError as err:
        raise InputError(str(err)) from None
    if record.scenario is not None and isinstance(scenario, dict) and isinstance(scenario.get("source"), str):
        record = replace(record, scenario=replace(record.scenario, source=scenario["source"]))
    return record


def _check_size(record: RunRecord, path: Path) -> None:
    """Refuse a declared network whose weights could not fit in the file, before anything is built."""
    parameters = record.model_kwargs.parameters()
    room = path.stat().st_size
    if parameters * BYTES_PER_PARAMETER > room + EXPANSION_SLACK:
        raise InputError(f"{path}: damaged checkpoint: model_kwargs declares a network of {parameters:,} parameters, more than a file "
                         f"of {room / 2**20:,.1f} MiB can hold; refusing to build it")


def check_trainable(shape: ModelShape | dict, source: str = "config") -> None:
    """Refuse a network to be trained that has more than :data:`MAX_PARAMETERS` parameters (a :class:`ConfigError`)."""
    model = shape if isinstance(shape, ModelShape) else from_dict(ModelShape, shape, source)
    parameters = model.parameters()
    if parameters > MAX_PARAMETERS:
        raise ConfigError(f"{source}: network: its widths make {parameters:,} parameters on this field, more than the "
                          f"{MAX_PARAMETERS:,} allowed; lower hidden, fc or the *_features, or pool more")


def network_from(payload: dict, which: str = "online", path: str | Path = "checkpoint") -> QNetwork:
    """The network of a checkpoint's raw ``model_kwargs`` and ``trainer`` state, rebuilt with its weights."""
    try:
        net = build_network(payload["model_kwargs"])
        net.load_state_dict(payload["trainer"][which])
    except (KeyError, TypeError, ValueError, RuntimeError, ConfigError) as err:
        raise InputError(f"{path}: damaged checkpoint: the network cannot be rebuilt ({type(err).__name__}: {first_line(err)})") from err
    return net

