# client: filled in by its layer
