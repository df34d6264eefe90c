"""Loaders: one module per input format, each returning a HOISequence."""
