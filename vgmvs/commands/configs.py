"""``vgmvs configs list | show NAME | copy NAME [DIR]``: the configs that ship with vgmvs, by name.

Every command that takes a config file also takes a bundled config's name (``vgmvs run ram_insertion_oracle``);
``copy`` writes one (or a group, or ``all``) to a folder to edit. A copied config's ``models/...`` and
``artifacts/...`` paths keep pointing at the bundled model and artifacts until you change them (see
``vgmvs.resources`` for how relative paths resolve).
"""

from __future__ import annotations

import argparse
from pathlib import Path


def _description(path: Path) -> str:
    """The first comment line of a config, without the ``#``."""
    for line in path.read_text().splitlines():
        if line.startswith("#"):
            text = line.lstrip("#").strip()
            if text and not text.startswith(("vgmvs ", "python ", "torchrun ")):
                return text
        elif line.strip():
            break
    return ""


# The command each folder's configs are for, in the order `configs list` shows them; a top-level config, and a
# real/ one but the teach configs, is a run config.
COMMANDS = {"": "vgmvs run / validate", "real": "vgmvs run / validate (a real arm)", "real_teach": "vgmvs teach",
            "collect": "vgmvs collect", "adapt": "vgmvs adapt", "bench": "vgmvs bench",
            "calibrate": "vgmvs calibrate hand-eye", "contact": "vgmvs contact-bench",
            "long_horizon": "vgmvs long-horizon run / bench / demo", "pretrain": "vgmvs pretrain",
            "learn": "vgmvs learn --recipe"}


def command_of(name: str) -> str:
    """The command a bundled config (by name, e.g. ``bench/table1``) is for."""
    folder = name.rpartition("/")[0]
    if folder == "real" and name.endswith("_teach"):
        folder = "real_teach"
    return COMMANDS.get(folder, f"configs/{folder}")


def cmd_configs(args: argparse.Namespace) -> int:
    from vgmvs import resources

    if args.action == "list":
        root = resources.folder("configs")
        names = resources.config_names()
        width = max(len(n) for n in names)
        order = list(COMMANDS.values())
        groups: dict[str, list[str]] = {}
        for name in names:
            groups.setdefault(command_of(name), []).append(name)
        for command in sorted(groups, key=lambda c: order.index(c) if c in order else len(order)):
            print(f"{command}:")
            for name in groups[command]:
                desc = _description(root / f"{name}.yaml")
                print(f"  {name:{width}s}  {desc[:100]}" if desc else f"  {name}")
        print(f"({len(names)} configs in {root}; `vgmvs configs copy NAME DIR` copies one out to edit)")
        return 0
    if args.action == "show":
        print(resources.config_path(args.name).read_text(), end="")
        return 0
    dest = Path(args.dir)
    written = resources.copy_config(args.name, dest, force=args.force)
    print(f"wrote {written}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("configs", help="list, show or copy out the bundled configs",
                              description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="action", required=True)
    sub.add_parser("list", help="bundled configs by name, grouped by the command they are for, with their first "
                   "comment line")
    q = sub.add_parser("show", help="print a bundled config")
    q.add_argument("name", help="e.g. ram_insertion_oracle or bench/table1")
    q = sub.add_parser("copy", help="copy a bundled config (a group such as bench, or all) into a folder")
    q.add_argument("name", help="e.g. ram_insertion_oracle, bench/table1, bench (the group) or all")
    q.add_argument("dir", nargs="?", default=".", help="destination folder or file name (default: .)")
    q.add_argument("--force", action="store_true", help="overwrite files that exist")
    p.set_defaults(func=cmd_configs)
