"""The ground station's model, renderers, adapters and textual screens (see docs/groundstation.md)."""
