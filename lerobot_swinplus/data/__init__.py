"""How training reads a LeRobot dataset faster, with the same items: patches of lerobot 0.6's
`DatasetReader`, installed when the plugin is imported (lerobot-train imports it before it loads its
dataset; a forked loader worker inherits them).

- `column_reads`: the delta-timestamp reads one column at a time (upstream's fix, after 0.6.1).
- `screen_cache` and `cached_items`: with `SWINPLUS_SCREEN_CACHE=1`, the screens decoded once into a
  memory-mapped file beside the dataset, and items that take their screens from it.
"""

from . import cached_items, column_reads


def install() -> None:
    column_reads.install()
    cached_items.install()
