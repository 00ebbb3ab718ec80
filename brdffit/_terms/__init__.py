"""Terms: the published formulas (one module each, with its citation), the geometry and the numerics they share."""
