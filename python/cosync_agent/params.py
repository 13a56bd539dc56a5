"""The topology's `params` table with typed look-ups (`cosync::sdk::Params`). Every key read
is remembered, so that `finish()` can refuse keys the model does not know: a typo never falls
back to a default silently."""

import json
import math

from .errors import ConfigError


def _show(value):
    """A JSON value as the Rust SDK prints it in messages (`-1`, not `-1.0`)."""
    if isinstance(value, float) and value.is_integer() and math.isfinite(value):
        return "%d" % value
    return json.dumps(value)


def _wrong_type(key, what, found):
    """`params.key: expected <what>, found a number (3)`: the JSON type found, and the value
    (the Rust SDK's wording)."""
    if found is None:
        kind = "null"
    elif isinstance(found, bool):
        kind = "a boolean"
    elif isinstance(found, (int, float)):
        kind = "a number"
    elif isinstance(found, str):
        kind = "a string"
    elif isinstance(found, list):
        kind = "an array"
    else:
        kind = "a table"
    return "params.%s: expected %s, found %s (%s)" % (key, what, kind, _show(found))


def _finite(v):
    return not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v)


class Params:
    """Wraps the `params` value of the configuration (a dict, or None when the topology has
    none)."""

    def __init__(self, value):
        self.value = value
        self.read = set()

    def get(self, key, default=None):
        """The raw value of `key` (any JSON value), or `default` when absent."""
        self.read.add(key)
        if isinstance(self.value, dict) and key in self.value:
            return self.value[key]
        return default

    def _given(self, key):
        self.read.add(key)
        return isinstance(self.value, dict) and key in self.value

    def f64_or(self, key, default):
        """A finite number (as a float), or `default` when absent."""
        if not self._given(key):
            return float(default)
        v = self.value[key]
        if not _finite(v):
            raise ConfigError("params.%s: expected a finite number, found %s" % (key, _show(v)))
        return float(v)

    def positive_or(self, key, default):
        """A finite number > 0, or `default` when absent."""
        x = self.f64_or(key, default)
        if not x > 0.0:
            raise ConfigError("params.%s: expected a number > 0, found %s" % (key, _show(x)))
        return x

    def vec_or(self, key, default):
        """A list of finite numbers (floats), or `default` when absent."""
        if not self._given(key):
            return [float(v) for v in default]
        v = self.value[key]
        if not isinstance(v, list):
            raise ConfigError("params.%s: expected an array of numbers, found %s" % (key, _show(v)))
        if not all(_finite(x) for x in v):
            raise ConfigError("params.%s: expected an array of finite numbers" % key)
        return [float(x) for x in v]

    def string_or(self, key, default):
        """A string, or `default` when absent."""
        if not self._given(key):
            return default
        v = self.value[key]
        if not isinstance(v, str):
            raise ConfigError(_wrong_type(key, "a string", v))
        return v

    def string(self, key):
        """A string that must be given."""
        if not self._given(key):
            raise ConfigError("params.%s: missing: expected a string" % key)
        return self.string_or(key, "")

    def bool_or(self, key, default):
        """A boolean (`true`/`false`, not `1` or `"yes"`), or `default` when absent."""
        if not self._given(key):
            return bool(default)
        v = self.value[key]
        if not isinstance(v, bool):
            raise ConfigError(_wrong_type(key, "a boolean (true or false)", v))
        return v

    def finish(self):
        """Refuses keys that no look-up asked for, naming the accepted ones."""
        if self.value is None:
            return
        if not isinstance(self.value, dict):
            raise ConfigError("params: expected a table, found %s" % _show(self.value))
        unknown = sorted(k for k in self.value if k not in self.read)
        if not unknown:
            return
        accepted = sorted(self.read)
        raise ConfigError(
            "params: unknown key%s %s (this model accepts: %s)"
            % (
                "s" if len(unknown) > 1 else "",
                ", ".join("`%s`" % k for k in unknown),
                ", ".join(accepted) if accepted else "none",
            )
        )
