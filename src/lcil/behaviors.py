"""Kept public name: `lcil.behaviors` is the module `lcil.world.behaviors` itself (one module, two names)."""

import sys

from lcil.world import behaviors as _module

sys.modules[__name__] = _module
