"""Kept public name: `lcil.expert` is the module `lcil.world.expert` itself (one module, two names)."""

import sys

from lcil.world import expert as _module

sys.modules[__name__] = _module
