"""``python -m halfpipe_cli`` is the ``halfpipe`` command."""

from halfpipe_cli.cli.commands import main

main()
