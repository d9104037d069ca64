"""auvplan.agents.checkpoint: a save/load round trip with plain types only, and every bad file an InputError.

tests/steps/test_train.py damages checkpoints written by a training run and checks the CLI's
exit code; here load() and network_from() themselves, on a tiny network built in the test.
"""

import os
import pickle
from dataclasses import asdict

import pytest
import torch

from auvplan.agents import checkpoint
from auvplan.agents.networks import QNetwork
from auvplan.errors import InputError, OutputError
from auvplan.schema import plain
from tests.agents.conftest import TINY_NETWORK

GLOBAL_SHAPE = (3, 4, 6, 8)  # (channels, layers, lat, lon)


class NotPlain:
    """A class instance: what weights_only=True refuses to unpickle."""


def tiny_network(seed: int) -> QNetwork:
    torch.manual_seed(seed)
    return QNetwork(GLOBAL_SHAPE, 5, 81, plain(asdict(TINY_NETWORK)))


def payload(n_auv: int = 2) -> dict:
    online, target = tiny_network(0), tiny_network(1)
    trainer = {"online": online.state_dict(), "target": target.state_dict(), "counters": {"episodes": 7, "steps": 140}, "epsilon": 0.25}
    return {"model_kwargs": online.kwargs, "trainer": trainer, "n_auv": n_auv, "agent": "GE-D3QN", "field_shape": [21, 4, 6, 8]}


@pytest.fixture
def saved(tmp_path):
    return checkpoint.save(tmp_path / "checkpoint.pt", payload())


def assert_same_weights(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for name in a:
        assert torch.equal(a[name], b[name]), name


def test_round_trip_keeps_everything_and_adds_the_format(saved):
    original = payload()
    back = checkpoint.load(saved)
    assert torch.load(saved, weights_only=True)["format"] == checkpoint.FORMAT
    assert back.record.model_kwargs.kwargs() == original["model_kwargs"]
    assert (back.record.n_auv, back.record.agent, back.record.field_shape, back.record.episodes) == (2, "GE-D3QN", (21, 4, 6, 8), 7)
    assert back.record.config is None and back.record.seed is None and back.record.sampling == "gradient"  # not in this file
    assert back.trainer["counters"] == {"episodes": 7, "steps": 140} and back.trainer["epsilon"] == 0.25
    for which in ("online", "target"):
        assert_same_weights(back.trainer[which], original["trainer"][which])
    assert not torch.equal(back.trainer["online"]["value.weight"], back.trainer["target"]["value.weight"])


def test_the_file_loads_with_weights_only(saved):
    raw = torch.load(saved, weights_only=True)  # plain types and tensors only: no class needed to read it
    assert raw["format"] == checkpoint.FORMAT and raw["n_auv"] == 2


def test_save_is_atomic_and_replaces_an_old_checkpoint(tmp_path, saved):
    checkpoint.save(saved, payload(n_auv=3))
    assert checkpoint.load(saved).record.n_auv == 3
    assert os.listdir(tmp_path) == ["checkpoint.pt"]


def test_save_into_a_missing_folder_is_an_output_error(tmp_path):
    with pytest.raises(OutputError, match=r"checkpoint.pt: cannot write \(No such file or directory\)"):
        checkpoint.save(tmp_path / "missing" / "checkpoint.pt", payload())


@pytest.mark.parametrize("which", ["online", "target"])
def test_network_from_rebuilds_the_network_with_its_weights(saved, which):
    back = checkpoint.load(saved)
    net = back.network(which)
    assert isinstance(net, QNetwork) and net.kwargs == payload()["model_kwargs"]
    assert_same_weights(net.state_dict(), payload()["trainer"][which])


def test_network_from_refuses_weights_of_another_network(saved):
    back = checkpoint.load(saved)
    back.trainer["online"].pop("value.bias")
    with pytest.raises(InputError, match=r"the network cannot be rebuilt \(RuntimeError"):
        back.network()
    with pytest.raises(InputError, match=r"the network cannot be rebuilt \(KeyError"):
        checkpoint.network_from({"model_kwargs": back.record.model_kwargs.kwargs(), "trainer": {}})


def test_a_missing_file_or_a_folder_is_no_checkpoint(tmp_path):
    for path in (tmp_path / "nothing.pt", tmp_path):
        with pytest.raises(InputError, match="no such checkpoint"):
            checkpoint.load(path)


@pytest.mark.parametrize("damage", ["truncated", "garbage", "first half of a zip"])
def test_a_damaged_file_is_an_input_error(saved, damage):
    data = saved.read_bytes()
    saved.write_bytes({"truncated": data[: len(data) // 2], "garbage": b"not a checkpoint at all", "first half of a zip": data[:1000]}[damage])
    with pytest.raises(InputError, match=r"checkpoint.pt: not a readable checkpoint \(corrupt or truncated"):
        checkpoint.load(saved)


def test_an_empty_file_is_an_input_error(tmp_path):
    (tmp_path / "empty.pt").write_bytes(b"")
    with pytest.raises(InputError, match="not a readable checkpoint"):
        checkpoint.load(tmp_path / "empty.pt")


def test_a_pickled_object_is_refused_not_unpickled(tmp_path):
    path = tmp_path / "object.pt"
    torch.save({"format": checkpoint.FORMAT, "model": NotPlain()}, path)
    with pytest.raises(InputError, match="not a readable checkpoint"):
        checkpoint.load(path)
    with path.open("wb") as handle:
        pickle.dump([1, 2], handle, protocol=2)  # a plain pickle, not a torch file
    with pytest.raises(InputError, match="not a readable checkpoint"):
        checkpoint.load(path)


FOREIGN = [({"weights": torch.zeros(2)}, "None"), ([torch.zeros(2)], "None"), ({"format": "auvplan-checkpoint/0"}, "'auvplan-checkpoint/0'")]


@pytest.mark.parametrize("content, found", FOREIGN, ids=["dict", "list", "old format"])
def test_a_torch_file_of_something_else_is_not_an_auvplan_checkpoint(tmp_path, content, found):
    torch.save(content, tmp_path / "other.pt")
    with pytest.raises(InputError, match=rf"other.pt: not an auvplan checkpoint \(format {found}, expected 'auvplan-checkpoint/1'\)"):
        checkpoint.load(tmp_path / "other.pt")


def test_a_checkpoint_without_its_parts_names_what_is_missing(tmp_path):
    torch.save({"format": checkpoint.FORMAT, "model_kwargs": {}}, tmp_path / "part.pt")
    with pytest.raises(InputError, match="part.pt: damaged checkpoint: trainer, n_auv missing"):
        checkpoint.load(tmp_path / "part.pt")
