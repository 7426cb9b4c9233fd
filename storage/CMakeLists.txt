# storage: filled in by its layer
