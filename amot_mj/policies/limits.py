"""The sizes a MAPPO network may have, for the trainer's checks and the policy loader's alike
(it imports nothing): (lowest, highest) of each."""

NETWORK_SIZES = {"blocks": (1, 16), "heads": (1, 64), "critic_blocks": (0, 16)}
