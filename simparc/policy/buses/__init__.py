"""Bus kinds, one plug-in per module (a module whose name starts with ``_`` is a helper)."""
