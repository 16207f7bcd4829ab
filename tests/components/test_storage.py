import pytest
import torch

from components.storage import (ExactCodec, Float16Codec, IntegerCodec, Quantized8Codec, field_codec,
                                observation_codec)


def test_quantised_codes_keep_the_exact_points_and_half_a_step_elsewhere():
    codec = Quantized8Codec(1.0)
    x = torch.linspace(-1, 1, 10001)
    codes = codec.encode("obs", x)
    assert codes.dtype == torch.uint8 and int(codes.min()) == 0 and int(codes.max()) == 254
    decoded = codec.decode(codes)
    assert decoded.dtype == torch.float32
    assert float((decoded - x).abs().max()) <= 1 / 254 + 1e-7
    exact = torch.tensor([-1.0, 0.0, 1.0])
    assert torch.equal(codec.decode(codec.encode("obs", exact)), exact)
    # a bound other than 1 scales the step
    wide = Quantized8Codec(4.0)
    assert float((wide.decode(wide.encode("obs", 4 * x)) - 4 * x).abs().max()) <= 4 / 254 + 1e-6


def test_quantised_saturates_within_half_a_step_and_refuses_beyond():
    codec = Quantized8Codec(1.0)
    assert codec.decode(codec.encode("obs", torch.tensor([1.0004, -1.0004]))).tolist() == [1.0, -1.0]
    with pytest.raises(ValueError, match=r"'obs' holds \|x\| = 1.5, outside the bound 1"):
        codec.encode("obs", torch.tensor([0.2, -1.5]))
    with pytest.raises(ValueError, match="outside the bound"):
        codec.encode("obs", torch.tensor([float("nan")]))


def test_float16_round_trip_and_overflow():
    codec = Float16Codec()
    x = torch.tensor([0.1, -3.25, 1000.5])
    decoded = codec.decode(codec.encode("obs", x))
    assert decoded.dtype == torch.float32
    assert torch.allclose(decoded, x, rtol=2**-11)
    with pytest.raises(ValueError, match="beyond float16's range"):
        codec.encode("obs", torch.tensor([1e6]))


def test_the_integer_codec_is_exact_and_refuses_what_it_cannot_hold():
    actions = torch.tensor([0, 5, 32767])
    codec = IntegerCodec(torch.int16, torch.long)
    stored = codec.encode("actions", actions)
    assert stored.dtype == torch.int16 and torch.equal(codec.decode(stored), actions)
    assert codec.decode(stored).dtype == torch.long
    with pytest.raises(ValueError, match=r"'actions' holds values in \[0, 40000\]"):
        codec.encode("actions", torch.tensor([0, 40000]))


def test_codec_choice_from_scheme_entries_and_config_names():
    assert isinstance(field_codec({"vshape": (1,), "dtype": torch.long}), IntegerCodec)
    same = field_codec({"vshape": (3,), "dtype": torch.uint8})
    assert type(same) is ExactCodec and same.stored == torch.uint8
    assert field_codec({"vshape": (3,)}).stored == torch.float32
    assert observation_codec("uint8", 1.0).stored == torch.uint8
    assert observation_codec("float16", None).stored == torch.float16
    with pytest.raises(ValueError, match="needs an env that declares obs_bound"):
        observation_codec("uint8", None)
    with pytest.raises(ValueError, match="must be one of"):
        observation_codec("int4", 1.0)
