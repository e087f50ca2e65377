from vgmvs.hookspecs import hookimpl


@hookimpl
def vgmvs_add_commands(subparsers) -> None:
    from vgmvs_pretrain.cli import register

    register(subparsers)
