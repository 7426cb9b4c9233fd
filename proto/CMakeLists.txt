# proto: filled in by its layer
