# server: filled in by its layer
