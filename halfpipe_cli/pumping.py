"""Deprecated path, kept for one release: this is :mod:`halfpipe_cli.model.pumping`
(import from there, or the public names from :mod:`halfpipe_cli`)."""

import sys

from halfpipe_cli.model import pumping as _module

sys.modules[__name__] = _module
