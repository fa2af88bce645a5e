"""Deprecated path, kept for one release: this is :mod:`halfpipe_cli.forward.batch`
(import from there, or the public names from :mod:`halfpipe_cli`)."""

import sys

from halfpipe_cli.forward import batch as _module

sys.modules[__name__] = _module
