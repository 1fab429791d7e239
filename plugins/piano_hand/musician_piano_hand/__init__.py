"""musician plugin piano_hand."""
