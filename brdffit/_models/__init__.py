"""Models: parameters, components and the Model they assemble (presets and component lists)."""
