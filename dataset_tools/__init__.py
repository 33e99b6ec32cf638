"""Dataset tools: the Atari Grand Challenge (AGC) layout (vocabulary, paths, reader, writers) and its
conversion to a LeRobot dataset (`agc-to-lerobot`). Imports nothing from `lerobot_swinplus`.

`dataset_tools` is a generic top-level name, so another distribution may ship a package of that name
too. `OWNER` tells ours apart: `lerobot_swinplus` checks it on import and names the clash instead of
failing later on a missing attribute.
"""

OWNER = "lerobot_policy_swinplus"
