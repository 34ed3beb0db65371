"""The heading encoding: continuous across θ = ±π with "sincos", the thesis's jump with "angle"."""

import math

import pytest
import torch

from lcil.models import BC, ModelSpec, build_model


def _model(heading):
    spec = ModelSpec(
        algo="bc",
        n_seeds=1,
        heading=heading,
        state_shift=(0.0, 0.0, 0.0, 10.0),
        state_scale=(100.0, 100.0, math.pi, 10.0),
    )
    return build_model(spec)


def test_sincos_is_continuous_where_angle_jumps():
    # Two cars heading north, a hair either side of θ = ±π: physically the same state.
    states = torch.tensor([[[50.0, 60.0, math.pi - 1e-4, 5.0], [50.0, 60.0, -math.pi + 1e-4, 5.0]]])
    z_sincos = _model("sincos").normalize(states)
    z_angle = _model("angle").normalize(states)
    assert z_sincos.shape[-1] == 5 and z_angle.shape[-1] == 4
    assert torch.allclose(z_sincos[0, 0], z_sincos[0, 1], atol=1e-3)
    assert (z_angle[0, 0] - z_angle[0, 1]).abs().max() > 1.9


@pytest.mark.parametrize("heading", ["sincos", "angle"])
def test_networks_read_the_encoded_width(heading):
    model = _model(heading)
    assert isinstance(model, BC)
    out = model.act(torch.zeros(1, 3, 4), None)
    assert out.shape == (1, 3, 2)


def test_old_checkpoint_specs_load_as_angle():
    d = ModelSpec(algo="bc", n_seeds=1).to_dict()
    del d["heading"]
    assert ModelSpec.from_dict(d).heading == "angle"
