"""The command line: the click verbs (`commands`), grouped help (`help`) and the click
types of numeric flags (`options`). Nothing here computes; each verb resolves its
scenario, calls the library and hands the result to `halfpipe_cli.report`."""


def main() -> None:
    """The ``halfpipe`` command (:func:`halfpipe_cli.cli.commands.main`)."""
    from halfpipe_cli.cli.commands import main as run

    run()
