"""``python -m halfpipe_cli`` is the ``halfpipe`` command."""

from halfpipe_cli.cli import main

main()
