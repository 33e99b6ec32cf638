"""Discovery shim: lerobot imports every installed distribution named `lerobot_policy_*`.

Importing this module imports the real package, which registers the `swinplus` policy config and
the `atari` env config with lerobot's registries.
"""

import lerobot_swinplus  # noqa: F401
