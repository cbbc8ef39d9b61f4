"""hexaplan application layer: translates between the world and planning."""
