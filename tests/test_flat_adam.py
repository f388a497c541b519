"""FlatAdam is torch's foreach Adam, bit for bit, and keeps its state_dict format."""

from __future__ import annotations

import io

import pytest
import torch

from v2f_cli.config import PPOConfig
from v2f_cli.learn.flat_adam import FlatAdam
from v2f_cli.learn.networks import ActorCritic
from v2f_cli.learn.ppo import RolloutBatch, ppo_update

CFG = PPOConfig(num_minibatches=4, epochs=2)


def torch_adam(model: torch.nn.Module) -> torch.optim.Adam:
    return torch.optim.Adam(model.parameters(), lr=CFG.lr, eps=CFG.adam_eps, foreach=True)


def flat_adam(model: torch.nn.Module) -> FlatAdam:
    return FlatAdam(model.parameters(), lr=CFG.lr, eps=CFG.adam_eps)


def model_and_batch(critic: str = "heads", rows: int = 256) -> tuple[ActorCritic, RolloutBatch]:
    torch.manual_seed(0)
    model = ActorCritic(7, 3, 2, critic=critic)  # type: ignore[arg-type]
    data = [torch.randn(rows, 7), torch.randn(rows, 3), torch.randn(rows) - 3]
    data += [torch.randn(rows, 2) * 4 for _ in range(3)]
    return model, RolloutBatch(*data)


def updates(model, optimizer, batch, n: int, seed: int = 0) -> None:
    generator = torch.Generator().manual_seed(seed)
    for _ in range(n):
        ppo_update(model, optimizer, batch, torch.tensor([0.3, 0.7]), CFG, generator)


def on_disk(state: dict) -> dict:
    """Through torch.save and torch.load, as a checkpoint goes (a state_dict holds the
    optimiser's live tensors)."""
    buffer = io.BytesIO()
    torch.save(state, buffer)
    buffer.seek(0)
    return torch.load(buffer)


def same_tensors(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def moments(optimizer: torch.optim.Optimizer) -> list[torch.Tensor]:
    state = optimizer.state_dict()["state"]
    return [state[i][k] for i in sorted(state) for k in ("step", "exp_avg", "exp_avg_sq")]


def same_moments(a: torch.optim.Optimizer, b: torch.optim.Optimizer) -> bool:
    return all(torch.equal(x, y) for x, y in zip(moments(a), moments(b), strict=True))


def resumed_from(saved_model: dict, saved_opt: dict, make_optimizer) -> ActorCritic:
    """A fresh model and optimiser loaded from a checkpoint, after two more updates."""
    model, batch = model_and_batch()
    model.load_state_dict(saved_model)
    optimizer = make_optimizer(model)
    optimizer.load_state_dict(on_disk(saved_opt))
    updates(model, optimizer, batch, 2, seed=1)
    return model


@pytest.mark.parametrize("critic", ["heads", "separate"])
def test_same_parameters_and_moments_as_torch_adam(critic: str) -> None:
    reference, batch = model_and_batch(critic)
    ours, _ = model_and_batch(critic)
    ref_opt, our_opt = torch_adam(reference), flat_adam(ours)
    updates(reference, ref_opt, batch, 3)
    updates(ours, our_opt, batch, 3)
    assert same_tensors(reference.state_dict(), ours.state_dict())
    assert same_moments(ref_opt, our_opt)
    # The parameters moved: a step that did nothing would also be "identical".
    assert not same_tensors(reference.state_dict(), model_and_batch(critic)[0].state_dict())


@pytest.mark.parametrize("saved_by", ["flat", "torch"])
def test_state_dict_round_trip_continues_exactly(saved_by: str) -> None:
    """Resume from a checkpoint of either optimiser (old runs saved torch's Adam)."""
    straight, batch = model_and_batch()
    straight_opt = flat_adam(straight)
    updates(straight, straight_opt, batch, 2)
    updates(straight, straight_opt, batch, 2, seed=1)

    first, _ = model_and_batch()
    first_opt = flat_adam(first) if saved_by == "flat" else torch_adam(first)
    updates(first, first_opt, batch, 2)
    saved_model, saved_opt = on_disk(first.state_dict()), on_disk(first_opt.state_dict())

    resumed = resumed_from(saved_model, saved_opt, flat_adam)
    assert same_tensors(straight.state_dict(), resumed.state_dict())
    # And the other way: torch's Adam resumes from FlatAdam's state_dict.
    back = resumed_from(saved_model, saved_opt, torch_adam)
    assert same_tensors(straight.state_dict(), back.state_dict())


def test_missing_gradient_falls_back_to_torch_adam() -> None:
    """A parameter without a gradient is skipped, and its step count stays behind, as in
    torch's Adam; later flat steps see unequal counts and keep to torch's step."""
    models = [torch.nn.Sequential(torch.nn.Linear(3, 4), torch.nn.Linear(4, 2)) for _ in "ab"]
    models[1].load_state_dict(models[0].state_dict())
    opts = [torch_adam(models[0]), flat_adam(models[1])]
    x = torch.randn(16, 3)
    for i in range(4):
        for model, opt in zip(models, opts, strict=True):
            opt.zero_grad(set_to_none=True)
            model(x).pow(2).mean().backward()
            if i == 1:
                model[1].bias.grad = None
            opt.step()
    assert same_tensors(models[0].state_dict(), models[1].state_dict())
    assert same_moments(opts[0], opts[1])
    steps = [float(s["step"]) for s in opts[1].state.values()]
    assert sorted(steps) == [3.0, 4.0, 4.0, 4.0]


def test_one_parameter_group_only() -> None:
    layer = torch.nn.Linear(2, 2)
    with pytest.raises(ValueError, match="one parameter group"):
        FlatAdam([{"params": [layer.weight]}, {"params": [layer.bias]}], lr=1e-3, eps=1e-5)
