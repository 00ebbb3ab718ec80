"""Data: measurements, channels, material cards, synthesis, and the file readers (io/)."""
