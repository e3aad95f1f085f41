"""Scene config bounds: ``min`` and ``max`` are inclusive."""

import dataclasses

import pytest

from warpanim.errors import ConfigError
from warpanim.scene import SceneConfig, check_config


@dataclasses.dataclass
class _Config(SceneConfig):
    count: int = dataclasses.field(default=4, metadata={"min": 1, "max": 64})
    gain: float = dataclasses.field(default=0.5, metadata={"min": 0.0, "max": 1.0})


@pytest.mark.parametrize("field,value", [("count", 1), ("count", 64), ("gain", 0.0), ("gain", 1.0)])
def test_a_value_equal_to_a_bound_is_accepted(field, value):
    cfg = check_config(dataclasses.replace(_Config(), **{field: value}))
    assert getattr(cfg, field) == value


@pytest.mark.parametrize("field,value,needle", [("count", 65, "must be <= 64"), ("gain", 1.0000001, "must be <= 1.0"),
                                                ("count", 0, "must be >= 1"), ("gain", -1e-9, "must be >= 0.0")])  # fmt: skip
def test_a_value_past_a_bound_is_refused_naming_it(field, value, needle):
    with pytest.raises(ConfigError, match=needle):
        check_config(dataclasses.replace(_Config(), **{field: value}))
