"""The one YAML parser of the project: `parse_yaml`, PyYAML's safe loader with no key given
twice, no aliases, YAML 1.2 floats and at most `MAX_YAML_VALUES` values."""

from __future__ import annotations

import functools

from amot_mj.io import first_line

__all__ = ["MAX_YAML_BYTES", "MAX_YAML_VALUES", "parse_yaml"]


@functools.cache
def _yaml_loader():
    import re

    import yaml

    class Loader(yaml.SafeLoader):
        """PyYAML's safe loader, refusing a key given twice in one mapping (YAML would keep the
        last) and every alias (``*name``: a few hundred bytes of nested aliases expand to
        billions of values); ``1e-3`` is a float, as in YAML 1.2 (YAML 1.1 reads a string)."""

        def compose_node(self, parent, index):
            if self.check_event(yaml.AliasEvent):
                event = self.peek_event()
                raise yaml.composer.ComposerError(
                    None, None, f"the alias *{event.anchor} (line {event.start_mark.line + 1}) "
                    "is not allowed; write the value out", event.start_mark)
            return super().compose_node(parent, index)

        def construct_mapping(self, node, deep=False):
            seen = set()
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":  # "<<:", flattened by the base
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    dup = key in seen
                except TypeError:  # an unhashable key: the base class names it
                    break
                if dup:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"key {key!r} is given twice (line "
                        f"{key_node.start_mark.line + 1}); keep one", key_node.start_mark)
                seen.add(key)
            return super().construct_mapping(node, deep)

    Loader.add_implicit_resolver(  # YAML 1.2 floats: 1e-3, 3E+4, .5 (the 1.1 forms stay)
        "tag:yaml.org,2002:float",
        re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
        list("-+0123456789."))
    return Loader


MAX_YAML_BYTES = 1 << 20  # one YAML text: a config or sweep file, a --set value
MAX_YAML_VALUES = 10_000  # values of one YAML text (a preset: ~40; a sweep file: ~400)


def _count_values(text: str) -> None:
    """At most `MAX_YAML_VALUES` values and no alias, counted with libyaml's event parser
    where PyYAML has it (about 20 times faster than building the values, which for a 1 MiB
    file of numbers takes seconds); without libyaml the size limit alone holds."""
    import yaml

    if not getattr(yaml, "__with_libyaml__", False):
        return
    n, line = 0, None
    try:
        for event in yaml.parse(text, Loader=yaml.CSafeLoader):
            if isinstance(event, yaml.AliasEvent):
                return  # the loader names the alias and its line
            if isinstance(event, yaml.ScalarEvent):
                n += 1
                if n > MAX_YAML_VALUES:
                    line = event.start_mark.line + 1
                    break
    except Exception:  # noqa: BLE001 - a text libyaml refuses: the loader names what is wrong
        return
    if line is not None:
        raise yaml.YAMLError(f"more than {MAX_YAML_VALUES} values (the {MAX_YAML_VALUES + 1}th "
                             f"on line {line}); a config or sweep file holds a few hundred - "
                             "is it one?")


def parse_yaml(text: str):
    """YAML text with the project's loader (safe; no key twice; no aliases; YAML 1.2 floats).

    Args:
        text: The YAML text; at most `MAX_YAML_BYTES` bytes and `MAX_YAML_VALUES` scalar values
            (counted where PyYAML has libyaml).

    Returns:
        The loaded value (a dict for a config or a sweep file; None for an empty text).

    Raises:
        yaml.YAMLError: A malformed text, a key given twice, an alias, too many bytes or values, or a value
            PyYAML cannot build (such as the date 2024-13-45); the message names what is wrong.
        RecursionError: Absurd nesting.
    """
    import yaml

    if len(text) > MAX_YAML_BYTES or len(text.encode("utf-8", "surrogatepass")) > MAX_YAML_BYTES:
        raise yaml.YAMLError(f"more than {MAX_YAML_BYTES} bytes")
    _count_values(text)
    try:
        return yaml.load(text, Loader=_yaml_loader())  # noqa: S506 - a SafeLoader subclass
    except (ValueError, TypeError, OverflowError) as err:  # a scalar PyYAML cannot construct
        raise yaml.YAMLError(f"a value cannot be read ({first_line(err)})") from None
