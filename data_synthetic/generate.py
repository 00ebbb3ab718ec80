"""Regenerate every file in data_synthetic/ bit for bit: python data_synthetic/generate.py [OUT_DIR]."""

import sys
from pathlib import Path

import brdffit

# (file name, material, model, pattern, seed); noise 2 % + floor 1e-4 1/sr everywhere.
FILES = [
    ("aluminium_blinn_in-plane.csv", "aluminium", "blinn", "in-plane", 1),
    ("aluminium_blinn_hemisphere.csv", "aluminium", "blinn", "hemisphere", 2),
    ("mgo_blinn_in-plane.csv", "mgo", "blinn", "in-plane", 3),
    ("mgo_blinn_hemisphere.csv", "mgo", "blinn", "hemisphere", 4),
    ("mgo_torrance-sparrow_in-plane.csv", "mgo", "torrance-sparrow", "in-plane", 5),
    ("aluminium_torrance-sparrow_in-plane.csv", "aluminium", "torrance-sparrow", "in-plane", 6),
    ("glass_blinn_in-plane.csv", "glass", "blinn", "in-plane", 7),
    ("mgo_blinn_hemisphere_rgb.csv", "mgo", "blinn", "hemisphere", 8),
    ("mgo_blinn_hemisphere_spectral.csv", "mgo", "blinn", "hemisphere", 9),
]
SAMPLES = {"mgo_blinn_hemisphere_spectral.csv": 600}  # per channel (7 wavelengths); 2000 elsewhere


def _channels(name: str) -> str | None:
    return "rgb" if name.endswith("_rgb.csv") else "spectral" if name.endswith("_spectral.csv") else None


def main(out: Path) -> None:
    for name, material, model, pattern, seed in FILES:
        m = brdffit.synthesize(material, model=model, pattern=pattern, samples=SAMPLES.get(name, 2000), noise=0.02,
                               floor=1e-4, seed=seed, channels=_channels(name))
        brdffit.save(m, out / name)


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parent)
