"""Raw multi-view video to a capture: decoding, background plates, foreground masks."""
