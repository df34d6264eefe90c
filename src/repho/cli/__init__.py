"""cli: the ``repho`` command."""
