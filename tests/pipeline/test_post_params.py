"""Out-of-range post-processing parameters are rejected naming the key and the range."""

import pytest

from usdrender.errors import InputError
from usdrender.pipeline import load_pipeline


@pytest.mark.parametrize("override, message", [
    ("ssao.radius=-1", "input should be greater than 0 (got -1)"),
    ("ssao.samples=0", "input should be greater than or equal to 1 (got 0)"),
    ("ssr.thickness=-0.1", "input should be greater than 0 (got -0.1)"),
    ("ssr.max_steps=0", "input should be greater than or equal to 1 (got 0)"),
    ("bloom.threshold=-1", "input should be greater than or equal to 0 (got -1)"),
    ("bloom.levels=0", "input should be greater than or equal to 1 (got 0)"),
    ("tonemap.operator=filmic", "input should be 'reinhard', 'reinhard_extended', 'aces_fitted', "
                                "'khronos_pbr_neutral', 'agx' or 'none' (got 'filmic')"),
    ("tonemap.white_point=0", "input should be greater than 0 (got 0)"),
])
def test_post_parameters_are_validated(override, message):
    with pytest.raises(InputError) as info:
        load_pipeline("default", [override])
    assert str(info.value) == f"--set {override}: {message}"
