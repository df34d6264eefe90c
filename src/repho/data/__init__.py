"""data: load, validate and convert inputs to one HOISequence (world z-up, metres, radians)."""
