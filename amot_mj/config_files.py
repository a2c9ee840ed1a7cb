"""Reading a config file: the size and path limits, the path checks and the YAML mapping
(`amot_mj.config.load_config` reads presets and user files through these)."""

from __future__ import annotations

from pathlib import Path

import yaml

from amot_mj.errors import ConfigError
from amot_mj.yaml_text import MAX_YAML_BYTES  # a config file (the presets: under 2 kB)

__all__ = ["MAX_PATH_CHARS", "MAX_YAML_BYTES", "check_config_path", "read_yaml"]

MAX_PATH_CHARS = 4096  # a config path (Linux's PATH_MAX)


def check_config_path(path: Path, presets) -> None:
    """ConfigError where the filesystem cannot even look ``path`` up (a NUL in it, a name
    longer than the filesystem allows, a loop of links); a missing file is named by the
    caller.

    Args:
        path: The config file's path.
        presets: The preset names, named in the message as the alternative.

    Raises:
        ConfigError: ``path`` holds a NUL, or looking it up fails otherwise than for a missing
            file or folder.
    """
    import errno

    if "\0" in str(path):
        raise ConfigError(f"config {str(path)[:80]!r} holds a NUL character, which no path "
                          f"may; use one of the presets {presets} or a path to a YAML file")
    try:
        path.stat()
    except OSError as err:
        if err.errno not in (errno.ENOENT, errno.ENOTDIR):
            text = str(path)
            raise ConfigError(f"config {text[:80]!r}{'...' if len(text) > 80 else ''} cannot be "
                              f"looked up ({err.strerror}); use one of the presets "
                              f"{presets} or a path to a YAML file") from None


def read_yaml(path: Path) -> dict:
    """A YAML file's mapping: at most `MAX_YAML_BYTES`, not empty, no key twice, no alias
    (`amot_mj.yaml_text.parse_yaml`).

    Args:
        path: The YAML file.

    Returns:
        The file's mapping of field: value.

    Raises:
        ConfigError: The file is too large, unreadable, not YAML, empty, or not a mapping.
    """
    from amot_mj.yaml_text import parse_yaml

    try:
        size = path.stat().st_size
        if size > MAX_YAML_BYTES:
            raise ConfigError(f"config file {path} has {size} bytes, more than the "
                              f"{MAX_YAML_BYTES} allowed; is it a config?")
        data = parse_yaml(path.read_text())
    except ConfigError as err:
        raise ConfigError(f"config file {path}: {err}") from None
    except (yaml.YAMLError, OSError, UnicodeDecodeError, RecursionError) as e:
        raise ConfigError(f"cannot parse config file {path}: {' '.join(str(e).split())[:300]}") \
            from None
    if data is None:
        raise ConfigError(f"config file {path} is empty; give at least one field (e.g. name: "
                          f"{path.stem}), or use a preset")
    if not isinstance(data, dict):
        raise ConfigError(f"config file {path} must hold a mapping of field: value")
    return data
