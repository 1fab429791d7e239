"""musician-drum-pad: an example musician plugin, one drum pad struck by a one-joint finger."""

__version__ = "0.1.0"
