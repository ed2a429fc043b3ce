"""Configuration overrides from Python, by the names ``--set`` takes (``reward.c2``)."""

import json
import math
from collections.abc import Mapping, Sequence


def toml_value(value):
    """``value`` as the TOML text an override's right-hand side holds."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if hasattr(value, "item") and not isinstance(value, (str, bytes)):
        value = value.item() if getattr(value, "ndim", 0) == 0 else value.tolist()
        return toml_value(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, Sequence):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot pass a {type(value).__name__} as a configuration value: {value!r}")


def override_texts(overrides=None, more=None):
    """The ``section.key=value`` texts of ``overrides`` (a mapping, or a sequence of such texts)
    and of ``more`` (keyword arguments whose names are ``section.key``)."""
    texts = []
    if overrides is None:
        pass
    elif isinstance(overrides, Mapping):
        texts += [f"{k}={toml_value(v)}" for k, v in overrides.items()]
    elif isinstance(overrides, Sequence) and not isinstance(overrides, str):
        for text in overrides:
            if not isinstance(text, str):
                raise TypeError(f"an override must be a 'section.key=value' string, got {text!r}")
            texts.append(text)
    else:
        raise TypeError(
            "overrides must be a mapping {'section.key': value} or a list of "
            f"'section.key=value' strings, got {type(overrides).__name__}"
        )
    for key, value in (more or {}).items():
        if "." not in key:
            raise TypeError(
                f"unexpected argument {key!r}: configuration overrides are named section.key "
                "(e.g. **{'reward.c2': 50}), or pass overrides={...}"
            )
        texts.append(f"{key}={toml_value(value)}")
    return texts
