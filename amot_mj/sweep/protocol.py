"""A sweep's protocol: which seed stream makes each choice, which test split it reads once, and
how many validation episodes a best-checkpoint check takes.

=========  ==================  ==========================  ==========  =============================
protocol   checkpoint choice   trials and the seed to ship  test split  validation episodes per check
=========  ==================  ==========================  ==========  =============================
1          validation          validation                   test        as the file says (default 10)
2          validation          selection                    test2       at least 30 (default 30)
3          validation          selection                    test3       at least 30 (default 30)
=========  ==================  ==========================  ==========  =============================

A sweep file without ``protocol:`` is protocol 1 (Table I v1 was produced under it); ``protocol:
2`` gives every trainer of the sweep, the executors included, ``validation.episodes`` (>= 30)
validation episodes per check, scores the search's trials and chooses the seed to ship on the
selection stream (``search.val_episodes`` and ``evaluate.val_episodes``, default 30), and reads
the test split ``test2``. Protocol 3 is protocol 2 with its own test split, ``test3``, for the
generalists' comparison over layouts (the presets, the held-out layouts and an event column
read alike; a sweep with a ``table`` section). The seed ranges are in `amot_mj.seeds`.
"""

from __future__ import annotations

from amot_mj.errors import ConfigError
from amot_mj.text import plural

PROTOCOLS = (1, 2, 3)
MIN_VALIDATION_EPISODES = 30  # protocol 2: episodes per best-checkpoint check, at least
DEFAULT_EPISODES = {1: 10, 2: 30, 3: 30}
TEST_SPLIT = {1: "test", 2: "test2", 3: "test3"}  # validation, search and selection episodes when unset


def check_protocol(where: str, value) -> int:
    """The sweep file's ``protocol`` (1, 2 or 3); ConfigError otherwise."""
    if isinstance(value, bool) or value not in PROTOCOLS:
        raise ConfigError(f"{where}: protocol = {value!r} must be one of {PROTOCOLS} (1: the "
                          "first protocol, Table I v1's; 2: separate selection seeds, a second "
                          "test split, >= 30 validation episodes per check; 3: protocol 2 with the test split "
                          "test3, for the generalists' table over layouts)")
    return int(value)


def selection_split(protocol: int) -> str:
    """The seed split that scores search trials and chooses the training seed to ship."""
    return "selection" if protocol >= 2 else "validation"


def test_split(protocol: int) -> str:
    """The seed split a frozen sweep of this protocol reads once (`amot_mj.seeds`)."""
    return TEST_SPLIT[protocol]


def default_episodes(protocol: int) -> int:
    """Validation, search and selection episodes when the sweep file leaves them out."""
    return DEFAULT_EPISODES[protocol]


def check_validation_episodes(where: str, protocol: int, episodes) -> None:
    """Protocols 2 and 3: a best-checkpoint check of fewer than 30 episodes is refused."""
    if protocol >= 2 and isinstance(episodes, int) and episodes < MIN_VALIDATION_EPISODES:
        raise ConfigError(f"{where} = {episodes}: protocol {protocol} checks each checkpoint on at least "
                          f"{plural(MIN_VALIDATION_EPISODES, 'validation episode')}; raise it to "
                          f"{MIN_VALIDATION_EPISODES} or more (or leave it out)")
